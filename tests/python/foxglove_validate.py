"""Validate the Foxglove messages of an MCAP recording against Foxglove's published JSON
Schemas, with the Python `jsonschema` package (read with the Python `mcap` package: both
independent of SAMe). Prints a JSON object: messages validated per schema name, and the
first errors.

Usage: foxglove_validate.py FILE.mcap SCHEMA_DIR   (SCHEMA_DIR holds <Name>.json, e.g.
SceneUpdate.json for foxglove.SceneUpdate)
"""
import json
import os
import sys

import jsonschema
from mcap.reader import make_reader

path, schema_dir = sys.argv[1], sys.argv[2]
validators = {}
validated, errors = {}, []
with open(path, "rb") as f:
    for schema, channel, message in make_reader(f).iter_messages():
        if schema is None or not schema.name.startswith("foxglove."):
            continue
        name = schema.name
        if name not in validators:
            with open(os.path.join(schema_dir, name.split(".", 1)[1] + ".json")) as s:
                published = json.load(s)
            cls = jsonschema.validators.validator_for(published)
            cls.check_schema(published)
            validators[name] = cls(published)
        for e in validators[name].iter_errors(json.loads(message.data)):
            if len(errors) < 10:
                errors.append({"schema": name, "path": list(e.absolute_path), "error": e.message})
        validated[name] = validated.get(name, 0) + 1
print(json.dumps({"validated": validated, "errors": errors}))
