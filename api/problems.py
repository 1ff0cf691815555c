"""The HTTP problem body, one shape for every error the service answers:
`{"detail": "<what went wrong>", "errors": ["field.path: reason", ...]}`."""

from __future__ import annotations

from typing import Any

from fastapi import HTTPException
from fastapi.responses import JSONResponse


def problem_body(detail: str, errors: list[str] | None = None) -> dict[str, Any]:
    return {"detail": detail, "errors": list(errors or [])}


def problem_response(code: int, detail: str, errors: list[str] | None = None,
                     headers: dict[str, str] | None = None) -> JSONResponse:
    """The problem as a response (exception handlers, ASGI middleware)."""
    return JSONResponse(problem_body(detail, errors), status_code=code, headers=headers)


def problem(code: int, detail: str, errors: list[str] | None = None,
            headers: dict[str, str] | None = None) -> HTTPException:
    """The problem as an exception to raise from a route."""
    return HTTPException(code, problem_body(detail, errors), headers=headers)
