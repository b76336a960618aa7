# MoldTools start-up hook, run by FreeCAD (App and GUI) for every Mod folder.
# FreeCAD 0.20 exec's this file without __file__, so the checkout is found among the Mod
# folders FreeCAD put on sys.path (resolving the Mod/MoldTools symlink tools/setup.sh makes).
def _moldtools_init() -> None:
    import os
    import sys

    import FreeCAD

    user_mod = os.path.join(FreeCAD.getUserAppDataDir(), "Mod", "MoldTools")
    for folder in [user_mod] + list(sys.path):
        if os.path.isfile(os.path.join(folder, "moldtools", "fc", "site_packages.py")):
            break
    else:
        FreeCAD.Console.PrintWarning("MoldTools: package folder not found on sys.path\n")
        return
    if folder not in sys.path:
        sys.path.append(folder)
    from moldtools.fc.site_packages import activate_venv, find_checkout

    checkout = find_checkout([folder])
    if checkout is None:
        FreeCAD.Console.PrintWarning(f"MoldTools: {folder} holds no Init.py\n")
        return
    ok, message = activate_venv(checkout)
    (FreeCAD.Console.PrintLog if ok else FreeCAD.Console.PrintWarning)(message + "\n")


_moldtools_init()
del _moldtools_init
