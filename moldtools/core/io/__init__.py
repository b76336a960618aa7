"""All file reading and writing of the core: mesh formats, centerline formats, outputs."""
