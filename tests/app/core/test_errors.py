"""The service errors: one class per status, and the API's problem JSON knows each of them."""

from __future__ import annotations

from gaitlab.app.api.problems import SLUGS, TITLES
from gaitlab.app.core import errors
from gaitlab.pipeline.errors import GaitlabError, UnsupportedFile


def _service_errors() -> list[type[errors.ServiceError]]:
    return [
        kind
        for kind in vars(errors).values()
        if isinstance(kind, type)
        and issubclass(kind, errors.ServiceError)
        and kind is not errors.ServiceError
    ]


def test_each_service_error_has_its_own_status_and_the_problem_json_names_it():
    kinds = _service_errors()
    statuses = [kind.status for kind in kinds]
    assert len(kinds) >= 9 and len(set(statuses)) == len(statuses)
    for kind in kinds:
        error = kind("what is wrong; what to do")
        assert isinstance(error, GaitlabError) and errors.status_of(error) == kind.status
        assert kind.status in TITLES and kind.status in SLUGS, kind


def test_pipeline_errors_and_plain_gaitlab_errors_have_a_status_too():
    assert errors.status_of(UnsupportedFile("not a C3D file")) == 422
    assert errors.status_of(GaitlabError("bad input")) == 400
    assert errors.headers_of(GaitlabError("bad input")) is None


def test_headers_travel_with_the_error_and_the_message_is_escaped():
    error = errors.NotAuthenticated("no token\x1b[2J", headers={"WWW-Authenticate": "Bearer"})
    assert errors.headers_of(error) == {"WWW-Authenticate": "Bearer"}
    assert str(error) == "no token\\x1b[2J"
