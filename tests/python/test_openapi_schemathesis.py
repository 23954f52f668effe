"""The API against its own OpenAPI document (schemathesis): every operation of
``/api/v1/openapi.json``, as the running bridge serves it (with the built-in plant, on
127.0.0.1 port 0), called with generated requests, valid and invalid, with the token. Checked:
no 5xx, every response (status, content type, body) as the document says.

Bounded: ``SCHEMATHESIS_MAX_EXAMPLES`` per operation (default 25), no deadline per example;
the whole module takes well under 60 s.
"""

import os

import pytest
import schemathesis
from hypothesis import HealthCheck, settings
from schemathesis.checks import (content_type_conformance, not_a_server_error,
                                 response_schema_conformance, status_code_conformance)

from bridge_proc import Bridge, wait_http

MAX_EXAMPLES = int(os.environ.get("SCHEMATHESIS_MAX_EXAMPLES", "25"))
CHECKS = [not_a_server_error, status_code_conformance, content_type_conformance,
          response_schema_conformance]


@pytest.fixture(scope="module")
def bridge():
    b = Bridge()
    try:
        wait_http(f"{b.base}/api/v1/status")
        yield b
    finally:
        b.stop()


@pytest.fixture(scope="module")
def api_schema(bridge):
    return schemathesis.openapi.from_url(f"{bridge.base}/api/v1/openapi.json")


# The telemetry WebSocket is included: generated GETs do not ask for the upgrade, and its
# JSON 426 (or 401/422) must be as the document says; the stream itself is tested in
# bridge/tests/api.rs and the browser test.
schema = schemathesis.pytest.from_fixture("api_schema")


@schema.parametrize()
@settings(max_examples=MAX_EXAMPLES, deadline=None,
          suppress_health_check=list(HealthCheck))
def test_the_api_answers_as_its_document_says(case, bridge):
    case.call_and_validate(base_url=bridge.base,
                           headers={"Authorization": f"Bearer {bridge.token}"},
                           checks=CHECKS, timeout=10)
