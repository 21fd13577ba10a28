import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import pytest


@pytest.fixture
def design_cli(tmp_path):
    """Run ``intervalws design MODEL --param b=.. --param L2=.. --slice rho1=1 --quantity Q``
    serially into tmp_path: returns (exit code, printed text, summary.json as a dict)."""
    import io
    import json
    from intervalws.cli import main

    def run(model, b, L2, quantity):
        buf = io.StringIO()
        rc = main(["design", model, "--param", f"b={b}", "--param", f"L2={L2}", "--slice",
                   "rho1=1", "--quantity", quantity, "--processes", "1",
                   "--out", str(tmp_path)], out=buf)
        summary = tmp_path / "summary.json"
        return rc, buf.getvalue(), json.loads(summary.read_text()) if summary.exists() else None
    return run
