"""Files smcgen writes: whole or not at all (atomic), and folders of generated code it owns
(folder: the manifest, ownership, staleness, integrity)."""
