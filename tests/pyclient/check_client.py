"""Uses the Python client that openapi-python-client generated from openapi/openapi.json
against the real server (tests/openapi_tools.rs runs it): typed models in and out, a
simulation, a CSV fit, a JSON fit and an error. Usage: check_client.py BASE_URL."""

import csv
import io
import sys

from gncvt_client import Client
from gncvt_client.api.fit import bench_default, fit
from gncvt_client.api.service import health
from gncvt_client.api.simulation import defaults, simulate
from gncvt_client.models import (
    BenchRow,
    ErrorBody,
    FitDocument,
    FitModel,
    FitRequest,
    Method,
    Parameters,
    SimulationRequest,
    SimulationResult,
    SolverParams,
    VehicleParams,
)
from gncvt_client.models.scenario_name import ScenarioName


def main(base_url: str) -> None:
    client = Client(base_url=base_url, timeout=300.0, raise_on_unexpected_status=True)
    assert health.sync(client=client).status == "ok"

    d = defaults.sync(client=client)
    assert isinstance(d.parameters, Parameters), d
    assert d.parameters.vehicle.mass_kg > 0
    assert "paper_fig8" in d.scenarios.additional_properties

    # A simulation with typed overrides; `parameters` of the answer is typed too. Unset
    # optional fields the client sends as null (`t_end_s=None`).
    req = SimulationRequest(
        scenario=ScenarioName.PAPER_FIG8,
        parameters=Parameters(
            vehicle=VehicleParams(mass_kg=1600.0),
            solver=SolverParams(method=Method.RKF45),
        ),
        sample_interval_s=0.05,
        t_end_s=2.0,
    )
    result = simulate.sync(client=client, body=req)
    assert isinstance(result, SimulationResult), result
    assert result.parameters.vehicle.mass_kg == 1600.0
    assert result.diagnostics.invariants.ok
    assert len(result.signals.time_s) == 41, len(result.signals.time_s)
    nulls = simulate.sync(
        client=client,
        body=SimulationRequest(parameters=None, t_end_s=None, sample_interval_s=0.5),
    )
    assert isinstance(nulls, SimulationResult), nulls

    # An error: 422 naming the field, as the typed error body.
    bad = simulate.sync_detailed(
        client=client,
        body=SimulationRequest(parameters=Parameters(vehicle=VehicleParams(mass_kg=-1.0))),
    )
    assert bad.status_code == 422, bad
    assert isinstance(bad.parsed, ErrorBody)
    assert bad.parsed.error.field == "parameters.vehicle.mass_kg", bad.parsed

    # The bench data set, fitted as CSV (`?model=`) and as JSON rows.
    data = bench_default.sync_detailed(client=client)
    assert data.status_code == 200
    text = data.content.decode()
    # openapi-python-client sends no text/csv bodies (JSON, forms and octet-stream only), so
    # the CSV fit goes through the generated client's own HTTP client; its answer is parsed
    # with the generated model.
    r = client.get_httpx_client().post(
        "/api/v1/fits",
        params={"model": FitModel.TANH.value},
        content=text.encode(),
        headers={"content-type": "text/csv"},
    )
    assert r.status_code == 200, r.text
    from_csv = FitDocument.from_dict(r.json())
    rows = [BenchRow(**{k: float(v) for k, v in row.items()}) for row in csv.DictReader(io.StringIO(text))]
    from_json = fit.sync(client=client, body=FitRequest(measurements=rows, model=FitModel.TANH))
    assert isinstance(from_json, FitDocument), from_json
    assert len(from_json.operating_points) == len(from_csv.operating_points) > 0
    point = from_json.operating_points[0]
    assert point.n > 0 and point.families, point
    assert from_json.variator.traction.mu_eff == from_csv.variator.traction.mu_eff
    # A batch through the generated client, its event stream read as the text it is
    # (declared as an object, the generated `batch_events` called from_dict on the text).
    from gncvt_client.api.batch import batch_events, create_batch, delete_batch
    from gncvt_client.models import BatchRequest

    body = BatchRequest.from_dict({"base": {"scenario": "paper_fig8", "t_end_s": 1.0},
                                   "vary": {"parameters.vehicle.mass_kg": [1400.0, 1600.0]},
                                   "outputs": ["distance_m"]})
    created = create_batch.sync_detailed(client=client, body=body)
    assert created.status_code == 202, created
    job = created.headers["location"].rsplit("/", 1)[1]
    stream = batch_events.sync(client=client, id=job)
    assert isinstance(stream, str) and "event: end" in stream, stream
    assert delete_batch.sync_detailed(client=client, id=job).status_code == 200
    # A cycle's points: CSV is the route's default answer, so a client that wants the JSON
    # model asks for it (an `Accept` header is not an OpenAPI parameter a generator offers).
    from gncvt_client.api.simulation import get_cycle
    from gncvt_client.models import SpeedTraceSpec

    json_client = Client(base_url=base_url, timeout=60.0, raise_on_unexpected_status=True,
                         headers={"Accept": "application/json"})
    trace = get_cycle.sync(client=json_client, name="udds")
    assert isinstance(trace, SpeedTraceSpec) and len(trace.time_s) == len(trace.speed_m_s) > 1000
    print("ok: defaults, simulation, null fields, 422, CSV fit, JSON fit, batch events, cycle")


if __name__ == "__main__":
    main(sys.argv[1])
