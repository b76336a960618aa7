"""Install metadata (package.xml, icons) and the venv activation that Init.py performs."""

from __future__ import annotations

import sys
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from fc.freecad_process import REPO, run_freecad
from moldtools.fc.site_packages import activate_venv, find_checkout, venv_python_version

NS = {"p": "https://wiki.freecad.org/Package_Metadata"}
PYTHON_DEPENDS = ["numpy", "scipy", "manifold3d", "scikit-image", "triangle", "cadquery"]


def test_package_xml():
    root = ET.parse(REPO / "package.xml").getroot()
    assert root.tag == f"{{{NS['p']}}}package" and root.get("format") == "1"
    assert root.findtext("p:name", namespaces=NS) == "MoldTools"
    assert root.findtext("p:license", namespaces=NS) == "LGPL-2.1-or-later"
    version = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["version"]
    assert root.findtext("p:version", namespaces=NS) == version
    assert [d.text for d in root.findall("p:depend", NS) if d.get("type") == "python"] == PYTHON_DEPENDS
    wb = root.find("p:content/p:workbench", NS)
    assert wb.findtext("p:classname", namespaces=NS) == "MoldToolsWorkbench"
    assert wb.findtext("p:subdirectory", namespaces=NS) == "./"
    for icon in (root.findtext("p:icon", namespaces=NS), wb.findtext("p:icon", namespaces=NS)):
        assert icon == "resources/icons/MoldTools.svg" and (REPO / icon).is_file()


@pytest.mark.freecad
def test_freecad_reads_package_xml(tmp_path):
    r = run_freecad("app_metadata.py", {"package_xml": str(REPO / "package.xml")}, tmp_path).result
    assert r["name"] == "MoldTools" and r["licenses"] == ["LGPL-2.1-or-later"]
    assert r["depends"] == PYTHON_DEPENDS
    assert r["workbenches"] == [{"classname": "MoldToolsWorkbench", "subdirectory": "./",
                                 "icon": "resources/icons/MoldTools.svg"}]


@pytest.mark.parametrize("svg", sorted((REPO / "resources" / "icons").glob("*.svg")), ids=lambda p: p.name)
def test_icons_are_small_svgs(svg: Path):
    root = ET.parse(svg).getroot()
    assert root.tag == "{http://www.w3.org/2000/svg}svg" and root.get("viewBox") == "0 0 64 64"
    assert len(list(root.iter())) >= 3 and svg.stat().st_size < 4000


def _fake_checkout(tmp_path: Path, python: str | None) -> Path:
    checkout = tmp_path / "checkout"
    (checkout / "moldtools" / "fc").mkdir(parents=True)
    (checkout / "Init.py").write_text("")
    (checkout / "moldtools" / "fc" / "site_packages.py").write_text("")
    if python is not None:
        venv = checkout / ".venv"
        major, minor = python.split(".")[:2]
        (venv / "lib" / f"python{major}.{minor}" / "site-packages").mkdir(parents=True)
        (venv / "pyvenv.cfg").write_text(f"home = /usr/bin\ninclude-system-site-packages = true\nversion = {python}\n")
    return checkout


def test_find_checkout_resolves_the_mod_symlink(tmp_path):
    checkout = _fake_checkout(tmp_path, None)
    mod = tmp_path / "Mod"
    mod.mkdir()
    (mod / "MoldTools").symlink_to(checkout)
    assert find_checkout([tmp_path / "elsewhere", mod / "MoldTools"]) == checkout.resolve()
    assert find_checkout([tmp_path]) is None


def test_venv_version_is_an_int_tuple(tmp_path):
    checkout = _fake_checkout(tmp_path, "3.11.2")
    assert venv_python_version(checkout / ".venv") == (3, 11, 2)
    assert venv_python_version(tmp_path / "none") is None


def _activate_fake(tmp_path, monkeypatch) -> tuple[bool, str, Path]:
    checkout = _fake_checkout(tmp_path, f"{sys.version_info[0]}.{sys.version_info[1]}.4")
    monkeypatch.setattr(sys, "path", ["/usr/lib/python3/dist-packages", *sys.path])
    ok, message = activate_venv(checkout)
    return ok, message, checkout / ".venv" / "lib" / f"python{sys.version_info[0]}.{sys.version_info[1]}" / "site-packages"


def test_activate_puts_venv_first(tmp_path, monkeypatch):
    monkeypatch.delitem(sys.modules, "numpy", raising=False)
    ok, message, sp = _activate_fake(tmp_path, monkeypatch)
    assert ok and str(sp) in message
    assert sys.path[0] == str(sp) and sys.path.count(str(sp)) == 1
    assert sys.path.index("/usr/lib/python3/dist-packages") > 0


def test_activate_reports_numpy_imported_elsewhere(tmp_path, monkeypatch):
    import numpy  # the real one, not from the fake venv: what another add-on may have done

    monkeypatch.setitem(sys.modules, "numpy", numpy)
    ok, message, sp = _activate_fake(tmp_path, monkeypatch)
    assert sys.path[0] == str(sp)
    assert not ok and "numpy was already imported" in message and "fix:" in message


@pytest.mark.parametrize("made_for", ["3.9.2", "3.13.5"])
def test_activate_refuses_a_venv_of_another_python(tmp_path, monkeypatch, made_for):
    checkout = _fake_checkout(tmp_path, made_for)
    monkeypatch.setattr(sys, "path", list(sys.path))
    ok, message = activate_venv(checkout, python=(3, 11))
    assert not ok and f"made for Python {made_for}" in message and "tools/setup.sh" in message
    assert all("checkout/.venv" not in p for p in sys.path)


def test_activate_without_venv(tmp_path):
    ok, message = activate_venv(_fake_checkout(tmp_path, None))
    assert not ok and "no virtual environment" in message and "tools/setup.sh" in message
