"""Helpers shared by the client scripts: a line on stdout says READY when
the client is listening; results go to stdout as one JSON document."""
import json
import sys


def ready(*extra):
    print("READY", *extra, flush=True)


def done(obj):
    json.dump(obj, sys.stdout)
    sys.stdout.write("\n")
    sys.stdout.flush()
