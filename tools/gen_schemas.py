"""Regenerate swingstrike/msgs/*_pb2.py from the .proto files in schemas/.

The schemas are the packaged ones (swingstrike.resources.schema_root: in a checkout, the
top-level schemas/) and the code goes into the swingstrike.msgs package it is imported
from: in a checkout, the source tree.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
from importlib import resources
from pathlib import Path

from swingstrike.resources import schema_root

SCHEMA_ROOT = schema_root()
PROTO_DIR = SCHEMA_ROOT / "swingstrike" / "msgs"
OUT_DIR = Path(str(resources.files("swingstrike.msgs")))


def proto_files() -> list[Path]:
    """Every .proto file of the project, sorted (the generated set is deterministic)."""
    return sorted(PROTO_DIR.glob("*.proto"))


def generate(out_root: Path) -> list[Path]:
    """Run protoc (from grpcio-tools) on every schema; returns the generated files.

    Files land in ``out_root/swingstrike/msgs/``.
    """
    try:
        from grpc_tools import protoc
    except ImportError as exc:  # pragma: no cover - dev dependency
        raise SystemExit("gen_schemas needs grpcio-tools: pip install -e '.[dev]'") from exc
    out_root.mkdir(parents=True, exist_ok=True)
    args = ["protoc", f"-I{SCHEMA_ROOT}", f"--python_out={out_root}"]
    args += [str(p.relative_to(SCHEMA_ROOT)) for p in proto_files()]
    rc = protoc.main(args)
    if rc != 0:
        raise SystemExit(f"protoc failed with status {rc}")
    return sorted((out_root / "swingstrike" / "msgs").glob("*_pb2.py"))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--check", action="store_true",
                        help="exit 1 if the committed generated code differs from schemas/")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        fresh = generate(Path(tmp))
        stale = []
        for path in fresh:
            target = OUT_DIR / path.name
            if not target.exists() or target.read_bytes() != path.read_bytes():
                stale.append(path.name)
                if not args.check:
                    shutil.copyfile(path, target)
        names = {p.name for p in fresh}
        extra = [p.name for p in OUT_DIR.glob("*_pb2.py") if p.name not in names]
        if args.check:
            if stale or extra:
                print(f"generated code is stale: {', '.join(stale + extra)}; "
                      "run: python -m swingstrike.tools.gen_schemas", file=sys.stderr)
                return 1
            print("generated code matches schemas/")
            return 0
        for name in extra:
            (OUT_DIR / name).unlink()
        print(f"generated {len(fresh)} modules in {OUT_DIR}"
              + (f" ({len(stale)} changed)" if stale else " (unchanged)"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
