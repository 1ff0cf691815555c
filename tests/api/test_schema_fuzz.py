"""Schema fuzzing: schemathesis against the live service's OpenAPI, every phase
(examples, coverage, fuzzing, stateful links), a fixed seed and a bounded number of
cases. The longer run is `bench/fuzz_api.py` with a larger `--max-examples`."""

from __future__ import annotations

import importlib.util
import json
import sys

import pytest

from api.app import create_app
from tests.api.conftest import ROOT

# ~30 s on an idle 2-core machine; the generous limit is for a machine shared with others
pytestmark = pytest.mark.timeout(420)

SEED = 20261216
MAX_EXAMPLES = 20  # ~1,000 cases


def _load_bench():
    spec = importlib.util.spec_from_file_location("fuzz_api", ROOT / "bench" / "fuzz_api.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["fuzz_api"] = module
    spec.loader.exec_module(module)
    return module


def test_openapi_links_name_existing_operations(settings_factory):
    """The stateful phase follows POST /plan's links: a link to an operation that does
    not exist (a renamed route) would silently test nothing."""
    schema = create_app(settings_factory()).openapi()
    operations = {op["operationId"] for path in schema["paths"].values()
                  for op in path.values()}
    links = schema["paths"]["/plan"]["post"]["responses"]["202"]["links"]
    assert len(links) >= 4
    for name, link in links.items():
        assert link["operationId"] in operations, name
        assert link["parameters"] == {"job_id": "$response.body#/id"}


def test_every_error_answer_is_documented_as_a_problem(settings_factory):
    schema = create_app(settings_factory()).openapi()
    for path, ops in schema["paths"].items():
        for method, op in ops.items():
            for code, response in op["responses"].items():
                if code.startswith(("4", "5")):
                    ref = json.dumps(response.get("content", {}))
                    assert "Problem" in ref or "Health" in ref, (method, path, code)


def test_schemathesis_finds_no_server_error_nor_schema_violation(tmp_path):
    fuzz = _load_bench()
    figures = fuzz.fuzz(MAX_EXAMPLES, SEED, workdir=tmp_path)
    assert figures["cases"] >= 500, figures
    assert set(figures["phases"]) == {"examples", "coverage", "fuzzing", "stateful"}
    assert not fuzz.failed(figures), json.dumps(figures, indent=2)
