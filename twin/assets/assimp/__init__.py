"""libassimp: finding the library and binding pyassimp to it (library, layout,
selftest), importing a file's scene as a Model (importer, with reader, rig, meshes,
materials, clips, memory) and exporting a file to another format (export).

Import from the modules themselves (twin.assets.assimp.importer.import_model, ...):
this package's own namespace stays empty, so its modules import each other without
a cycle through it."""
