# A spec that tries to run code when loaded; only plain YAML is accepted.
name: !!python/object/apply:os.system ["echo owned"]
