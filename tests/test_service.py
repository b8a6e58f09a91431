"""The completion service (visuotactile serve): good requests give meshes, bad ones one-line 4xx."""
import asyncio
import io as _io
import json
import socket
import threading
import time
import warnings

import numpy as np
import pytest
import trimesh

pytest.importorskip("fastapi")
pytest.importorskip("httpx")

import httpx  # noqa: E402

with warnings.catch_warnings():       # Starlette's note that its TestClient will move to httpx2
    warnings.simplefilter("ignore")
    from fastapi.testclient import TestClient  # noqa: E402

from visuotactile import io  # noqa: E402
from visuotactile.cli import main  # noqa: E402
from visuotactile.completion import complete  # noqa: E402
from visuotactile.errors import InputError  # noqa: E402
from visuotactile.sensing.camera import Camera, render_depth  # noqa: E402
from visuotactile.service import ServiceConfig, create_app  # noqa: E402

#: intrinsics of the small depth image below
K = {"fx": 100.0, "fy": 100.0, "cx": 40.0, "cy": 30.0, "width": 80, "height": 60}


@pytest.fixture(scope="module")
def view():
    mesh = trimesh.creation.icosphere(subdivisions=2, radius=0.05)
    mesh.apply_translation([0.0, 0.0, 1.0])
    depth = render_depth(mesh, Camera())
    touch = np.array([[0.0, 0.0, 1.045], [0.02, 0.01, 1.04], [-0.01, 0.02, 1.04]])
    return depth, touch


@pytest.fixture(scope="module")
def client():
    with TestClient(create_app()) as c:
        yield c


def cloud_bytes(points, ext: str, tmp_path) -> bytes:
    return io.write_cloud(tmp_path / f"c{ext}", points).read_bytes()


def depth_image() -> np.ndarray:
    """Metres: a sphere of 5 cm radius 0.6 m in front of a camera with intrinsics K."""
    v, u = np.mgrid[0:K["height"], 0:K["width"]]
    d = np.stack([(u - K["cx"]) / K["fx"], (v - K["cy"]) / K["fy"], np.ones(u.shape)], -1)
    c, r = np.array([0.0, 0.0, 0.6]), 0.05
    a, b = (d * d).sum(-1), (d @ c)
    disc = b * b - a * (c @ c - r * r)
    with np.errstate(invalid="ignore"):
        return np.where(disc > 0, (b - np.sqrt(disc)) / a, 0.0)


def check_mesh(response, fmt="ply") -> dict:
    assert response.status_code == 200, response.text
    mesh = trimesh.load(_io.BytesIO(response.content), file_type=fmt, force="mesh")
    assert len(mesh.faces) > 100
    report = json.loads(response.headers["x-report"])
    assert report["mesh"]["faces"] == len(mesh.faces) or fmt != "ply"
    assert {"grid", "timings_s", "warnings", "served"} <= set(report)
    return report


@pytest.mark.parametrize("ext,content_type", [(".ply", "application/x-ply"),
                                              (".npy", "application/x-npy"),
                                              (".pcd", "application/x-pcd"),
                                              (".xyz", "text/plain")])
def test_a_cloud_body_gives_a_mesh_and_its_report(client, view, tmp_path, ext, content_type):
    r = client.post("/complete?method=partial", content=cloud_bytes(view[0], ext, tmp_path),
                    headers={"content-type": content_type})
    report = check_mesh(r)
    assert report["method"] == "partial" and report["grid"]["dim"] == 40
    assert r.headers["content-type"] == "application/x-ply"
    assert report["mesh"]["watertight"] is None          # checked only with report=full


def test_a_full_report_is_the_command_lines(client, view, tmp_path):
    r = client.post("/complete?method=partial&report=full",
                    content=cloud_bytes(view[0], ".npy", tmp_path),
                    headers={"content-type": "application/x-npy"})
    mesh = check_mesh(r)["mesh"]
    direct = complete(view[0], method="partial").mesh
    assert mesh["watertight"] is direct.is_watertight
    if direct.is_watertight:
        assert mesh["volume_m3"] == pytest.approx(direct.volume, rel=1e-6)


def test_octet_stream_takes_the_cloud_format_from_the_query(client, view, tmp_path):
    body = cloud_bytes(view[0], ".npy", tmp_path)
    for fmt in ("obj", "stl", "glb"):
        r = client.post(f"/complete?method=partial&cloud_format=npy&format={fmt}", content=body,
                        headers={"content-type": "application/octet-stream"})
        check_mesh(r, fmt)


def test_the_network_methods_complete_with_the_shipped_networks(client, view, tmp_path):
    body = cloud_bytes(view[0], ".npy", tmp_path)
    r = client.post("/complete?method=cnn", content=body,
                    headers={"content-type": "application/x-npy"})
    report = check_mesh(r)
    direct = complete(view[0], method="cnn")
    assert report["mesh"]["faces"] == len(direct.mesh.faces)
    assert report["uncertainty"] is not None and report["precision"] == "fp32"


def test_next_move_is_the_command_lines(client, view, tmp_path):
    """A robot's active-touch step over the network: the move comes back in the report."""
    from types import SimpleNamespace

    from visuotactile.completion.command import next_move_report

    body = cloud_bytes(view[0], ".npy", tmp_path)
    r = client.post("/complete?method=cnn&next_move=true&candidates=16", content=body,
                    headers={"content-type": "application/x-npy"})
    move = check_mesh(r)["next_move"]
    assert move["frame"] == "camera" and move["candidates"] == 16 and move["touches"] == 0
    direct = next_move_report(complete(view[0], method="cnn"), None, SimpleNamespace(
        move_policy="uncertainty", candidates=16, seed=0, frame="camera"))
    np.testing.assert_allclose(move["move"]["start_pose"], direct["move"]["start_pose"],
                               atol=1e-9)
    assert move["move"]["start_pose"][2][3] > 1.0            # behind the ball, from the camera
    assert move["move"]["direction"][2] < 0.0                # moving towards the camera
    for query, words in (("method=partial&next_move=true", "network"),
                         ("method=cnn&candidates=8", "goes with next_move"),
                         ("method=cnn&next_move=true&candidates=0", "from 1 to"),
                         ("method=cnn&next_move=maybe", "true or false")):
        bad = client.post(f"/complete?{query}", content=body,
                          headers={"content-type": "application/x-npy"})
        assert bad.status_code == 400 and words in bad.json()["error"], (query, bad.text)


def test_multipart_depth_and_touches(client, view, tmp_path):
    files = {"depth": ("view.pcd", cloud_bytes(view[0], ".pcd", tmp_path)),
             "tactile": ("touch.xyz", cloud_bytes(view[1], ".xyz", tmp_path))}
    report = check_mesh(client.post("/complete?method=partial", files=files))
    assert report["depth"] == "view.pcd" and report["tactile"] == "touch.xyz"
    without = check_mesh(client.post("/complete?method=partial", files={"depth": files["depth"]}))
    # the touches lie behind the depth: they stretch the completed shape
    assert report["mesh"]["bounds_m"][1][2] > without["mesh"]["bounds_m"][1][2] + 0.005


def test_a_depth_image_with_its_intrinsics_and_mask(client):
    z = depth_image()
    png = _io.BytesIO()
    import imageio.v3 as iio

    iio.imwrite(png, np.round(z * 1000).astype(np.uint16), extension=".png")
    npy = _io.BytesIO()
    np.save(npy, z)
    mask = _io.BytesIO()                     # the left half of the image
    iio.imwrite(mask, np.where(np.arange(K["width"]) < K["cx"], 255, 0).astype(np.uint8)
                [None].repeat(K["height"], 0), extension=".png")
    yaml_k = (f"width: {K['width']}\nheight: {K['height']}\n"
              f"K: [{K['fx']}, 0, {K['cx']}, 0, {K['fy']}, {K['cy']}, 0, 0, 1]\n")
    a = check_mesh(client.post("/complete?method=partial", files={
        "depth_image": ("depth.png", png.getvalue()),
        "intrinsics": ("camera.json", json.dumps(K))}))
    b = check_mesh(client.post("/complete?method=partial", files={
        "depth_image": ("depth.npy", npy.getvalue()),
        "intrinsics": ("camera_info.yaml", yaml_k), "mask": ("mask.png", mask.getvalue())}))
    # a plain form field holds the intrinsics' JSON as well
    c = check_mesh(client.post("/complete?method=partial",
                               files={"depth_image": ("depth.png", png.getvalue())},
                               data={"intrinsics": json.dumps(K)}))
    assert a["depth_image"] == "depth.png" and a["depth"] is None
    for rep in (a, b, c):      # the sphere's front is at 0.55 m, its grid centred behind it
        assert 0.55 < rep["grid"]["center"][2] < 0.6
    np.testing.assert_allclose(a["grid"]["center"], c["grid"]["center"], atol=1e-9)
    assert b["grid"]["center"][0] < a["grid"]["center"][0] - 0.01    # the masked half only


def test_bad_input_is_a_one_line_4xx(client, view, tmp_path):
    npy = cloud_bytes(view[0], ".npy", tmp_path)
    few = cloud_bytes(view[0][:3], ".npy", tmp_path)
    mm = cloud_bytes(view[0] * 1000.0, ".npy", tmp_path)

    def message(call):
        with pytest.raises(InputError) as exc:
            call()
        return str(exc.value)

    cases = [  # (query, body, content type, status, the message or a part of it)
        ("method=partial", b"garbage", "application/x-ply", 400, "cannot read as a PLY"),
        ("method=partial", b"\x93NUMPY garbage", "application/x-npy", 400, "cannot read as a .npy"),
        ("method=partial", b"1 2\n3 4\n", "text/plain", 400, "expected at least 3 columns"),
        ("method=partial", b"", "application/x-npy", 400, "the request body is empty"),
        ("method=partial", npy, "image/jpeg", 415, "unsupported Content-Type 'image/jpeg'"),
        ("method=partial", npy, None, 415, "unsupported Content-Type"),
        ("method=partial", npy, "application/octet-stream", 415, "needs ?cloud_format="),
        ("method=nope", npy, "application/x-npy", 400, "unknown completion method 'nope'"),
        ("method=partial&format=dxf", npy, "application/x-npy", 400, "unknown mesh format 'dxf'"),
        ("method=partial&cloud_format=las", npy, "application/octet-stream", 400,
         "unknown cloud_format 'las'"),
        ("methd=cnn", npy, "application/x-npy", 400, "unknown query parameter(s) methd"),
        ("method=partial&symmetric=true", npy, "application/x-npy", 400,
         "symmetric applies to the network methods"),
        ("method=cnn&symmetric=maybe", npy, "application/x-npy", 400, "symmetric must be true"),
        ("method=partial&report=all", npy, "application/x-npy", 400, "unknown report 'all'"),
        ("method=partial&method=cnn", npy, "application/x-npy", 400, "given more than once"),
        # the same one-line messages as complete() and the command line
        ("method=partial", few, "application/x-npy", 400,
         message(lambda: complete(view[0][:3], method="partial"))),
        ("method=cnn", mm, "application/x-npy", 400,
         message(lambda: complete(view[0] * 1000.0, method="cnn"))),
    ]
    for query, body, ctype, status, text in cases:
        headers = {} if ctype is None else {"content-type": ctype}
        r = client.post(f"/complete?{query}", content=body, headers=headers)
        assert r.status_code == status, (query, ctype, r.text)
        error = r.json()["error"]
        assert text in error and "\n" not in error, (query, error)


def test_bad_multipart_requests_are_named(client, view, tmp_path):
    cloud = cloud_bytes(view[0], ".npy", tmp_path)
    cases = [
        ({"depth": ("d.npy", cloud), "color": ("c.png", b"x")}, 400, "unknown part(s) 'color'"),
        ({"tactile": ("t.npy", cloud)}, 400, "needs one of the parts 'depth'"),
        ({"depth": ("d.npy", cloud), "depth_image": ("i.png", b"x")}, 400, "; it has both"),
        ({"depth": ("cloud.las", cloud)}, 415, "part 'depth' (file name 'cloud.las')"),
        ({"depth": ("d.npy", b"junk")}, 400, "part 'depth': cannot read as a .npy"),
        ({"depth_image": ("i.png", b"x")}, 400, "needs part 'intrinsics'"),
        ({"depth_image": ("i.png", b"not a png"), "intrinsics": ("k.json", json.dumps(K))},
         400, "cannot read as a PNG image"),
        ({"depth_image": ("i.npy", _npy(np.zeros((60, 80)))),
          "intrinsics": ("k.json", json.dumps(K))}, 400, "no pixel with a depth"),
        ({"depth_image": ("i.npy", _npy(np.ones((10, 10)))),
          "intrinsics": ("k.json", json.dumps(K))}, 400, "10 x 10 pixels but the intrinsics"),
        ({"depth_image": ("i.npy", _npy(np.ones((60, 80)))),
          "intrinsics": ("k.json", "{not json")}, 400, "the intrinsics: not JSON"),
        ({"depth": ("d.npy", cloud), "mask": ("m.png", b"x")}, 400, "'mask' goes with"),
    ]
    for files, status, text in cases:
        r = client.post("/complete?method=partial", files=files)
        assert r.status_code == status, (list(files), r.text)
        assert text in r.json()["error"], (list(files), r.json())
    r = client.post("/complete?method=partial", content=b"--xyz\r\ngarbage",
                    headers={"content-type": "multipart/form-data; boundary=xyz"})
    assert r.status_code == 400


def _npy(array) -> bytes:
    buf = _io.BytesIO()
    np.save(buf, array)
    return buf.getvalue()


def test_a_body_over_the_limit_is_413_and_the_server_lives_on(view, tmp_path):
    app = create_app(max_body_mb=0.01, preload=False)
    big = cloud_bytes(np.repeat(view[0], 2, axis=0), ".npy", tmp_path)      # 57 KB
    with TestClient(app) as c:
        r = c.post("/complete?method=partial", content=big,
                   headers={"content-type": "application/x-npy"})
        assert r.status_code == 413 and "at most 0.01 MB (--max-body-mb)" in r.json()["error"]

        def chunks():                      # no Content-Length: counted while it arrives
            for i in range(0, len(big), 4096):
                yield big[i:i + 4096]
        r = c.post("/complete?method=partial", content=chunks(),
                   headers={"content-type": "application/x-npy"})
        assert r.status_code == 413 and "over 0.01 MB" in r.json()["error"]
        r = c.post("/complete?method=partial", files={"depth": ("d.npy", big)})
        assert r.status_code == 413
        assert c.get("/health").json()["status"] == "ok"


def test_too_many_at_once_are_refused_with_503(view, tmp_path):
    app = create_app(max_concurrent=1, preload=False)
    service = app.state.service
    answer = service.answer

    async def slower(*args):
        await asyncio.sleep(0.3)
        return await answer(*args)

    service.answer = slower
    body = cloud_bytes(view[0], ".npy", tmp_path)

    async def both():
        transport = httpx.ASGITransport(app=app)
        async with httpx.AsyncClient(transport=transport, base_url="http://test") as c:
            post = c.post("/complete?method=partial", content=body,
                          headers={"content-type": "application/x-npy"})
            first, second = await asyncio.gather(post, c.post(
                "/complete?method=partial", content=body,
                headers={"content-type": "application/x-npy"}))
            health = await c.get("/health")
        return first, second, health

    first, second, health = asyncio.run(both())
    assert sorted([first.status_code, second.status_code]) == [200, 503]
    busy = second if second.status_code == 503 else first
    assert "the service is busy" in busy.json()["error"] and busy.headers["retry-after"] == "1"
    assert health.json()["refused"] == 1


def test_a_view_computed_alone_holds_the_batcher_busy():
    # an idle service completes a view in one call to a thread, outside any batch; the
    # views that arrive meanwhile must see the service busy and gather into a batch
    from visuotactile.service import _Batcher

    async def go():
        batcher = _Batcher(None, 0.002, 8, 1, None)
        before = batcher.idle()
        async with batcher.alone():
            during = batcher.idle()
            slot_taken = batcher.free.locked()
        return before, during, slot_taken, batcher.idle()

    assert asyncio.run(go()) == (True, False, True, True)


def test_concurrent_views_of_a_network_method_share_a_batch(view, tmp_path):
    app = create_app(batch_window_ms=200, preload=False)
    depth, touch = view
    bodies = [cloud_bytes(depth + [dx, 0.0, 0.0], ".npy", tmp_path) for dx in (0.0, 0.01, 0.02)]

    async def all_three():
        transport = httpx.ASGITransport(app=app)
        async with httpx.AsyncClient(transport=transport, base_url="http://test",
                                     timeout=60) as c:
            return await asyncio.gather(*[c.post(
                "/complete?method=depth-cnn", content=b,
                headers={"content-type": "application/x-npy"}) for b in bodies])

    answers = asyncio.run(all_three())
    reports = [check_mesh(r) for r in answers]
    assert max(rep["served"]["batch_size"] for rep in reports) >= 2
    for dx, rep in zip((0.0, 0.01, 0.02), reports):   # each answer is its own view's
        direct = complete(depth + [dx, 0.0, 0.0], method="depth-cnn")
        np.testing.assert_allclose(rep["mesh"]["bounds_m"], direct.mesh.bounds, atol=1e-4)


def test_health_and_methods(client):
    health = client.get("/health").json()
    from visuotactile.models.device import resolve_device

    assert health["status"] == "ok" and health["device"] == str(resolve_device("auto"))
    assert {"cnn", "depth-cnn"} <= set(health["networks_loaded"])
    methods = {m["name"]: m for m in client.get("/methods").json()["methods"]}
    assert {"cnn", "depth-cnn", "partial", "convex-hull", "gpis"} <= set(methods)
    assert methods["cnn"]["network"] and "# Model card: `cnn`" in methods["cnn"]["model_card"]
    assert not methods["convex-hull"]["network"] and methods["convex-hull"]["model_card"] is None
    assert methods["cnn"]["options"] == ["symmetric"] and methods["partial"]["options"] == []
    assert "surface" in methods["cnn"]["python_options"] and methods["gpis"]["summary"]
    r = client.get("/nowhere")
    assert r.status_code == 404 and r.json() == {"error": "Not Found"}
    r = client.delete("/complete")
    assert r.status_code == 405 and r.headers["allow"] == "POST"


def test_the_openapi_schema_describes_what_complete_takes_and_answers(client, view, tmp_path):
    from visuotactile.service import MESH_CONTENT_TYPES, PARTS, QUERY_PARAMETERS

    op = client.get("/openapi.json").json()["paths"]["/complete"]["post"]
    params = {p["name"]: p for p in op["parameters"]}
    assert list(params) == list(QUERY_PARAMETERS)
    assert {"cnn", "convex-hull"} <= set(params["method"]["schema"]["enum"])
    assert params["format"]["schema"]["enum"] == list(MESH_CONTENT_TYPES)
    body = op["requestBody"]["content"]
    assert {"application/x-ply", "application/x-pcd", "application/octet-stream"} <= set(body)
    assert list(body["multipart/form-data"]["schema"]["properties"]) == list(PARTS)
    assert set(op["responses"]["200"]["content"]) == set(MESH_CONTENT_TYPES.values())
    assert {"400", "413", "415", "422", "503"} <= set(op["responses"])
    # what the schema says is what the service does: every enum value of a parameter is taken
    ply = cloud_bytes(view[0], ".ply", tmp_path)
    for fmt in params["format"]["schema"]["enum"]:
        r = client.post(f"/complete?method=partial&format={fmt}", content=ply,
                        headers={"content-type": "application/x-ply"})
        assert r.status_code == 200 and r.headers["content-type"] == MESH_CONTENT_TYPES[fmt]
    for report in params["report"]["schema"]["enum"]:
        r = client.post(f"/complete?method=partial&report={report}", content=ply,
                        headers={"content-type": "application/x-ply"})
        assert r.status_code == 200


def test_the_server_still_answers_after_garbage(client, view, tmp_path):
    rng = np.random.default_rng(0)
    kinds = ["application/x-ply", "application/x-pcd", "application/x-npy", "text/plain",
             "multipart/form-data; boundary=b"]
    starts = [b"ply\n", b"# .PCD v0.7\nFIELDS x y z\n", b"\x93NUMPY\x01\x00", b"", b"--b\r\n"]
    for i in range(40):
        junk = starts[i % 5] + rng.integers(0, 256, int(rng.integers(0, 600)), np.uint8).tobytes()
        r = client.post("/complete?method=partial", content=junk,
                        headers={"content-type": kinds[i % 5]})
        assert 400 <= r.status_code < 500, (i, r.status_code, r.text)
    assert client.get("/health").json()["status"] == "ok"
    r = client.post("/complete?method=partial", content=cloud_bytes(view[0], ".npy", tmp_path),
                    headers={"content-type": "application/x-npy"})
    check_mesh(r)


def test_uvicorn_serves_health_on_a_port():
    import uvicorn

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    server = uvicorn.Server(uvicorn.Config(create_app(preload=False), host="127.0.0.1",
                                           port=port, log_level="warning"))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    try:
        deadline = time.time() + 20
        while not server.started and time.time() < deadline:
            time.sleep(0.05)
        r = httpx.get(f"http://127.0.0.1:{port}/health", timeout=5)
        assert r.status_code == 200 and r.json()["status"] == "ok"
    finally:
        server.should_exit = True
        thread.join(timeout=10)


def test_the_command_line_refuses_bad_settings_in_one_line(capsys, monkeypatch):
    import sys

    assert main(["serve", "--max-concurrent", "0"]) == 2
    assert capsys.readouterr().err.strip() == \
        "visuotactile serve: error: --max-concurrent must be at least 1; got 0"
    assert main(["serve", "--port", "70000"]) == 2
    assert "--port must be 0 to 65535" in capsys.readouterr().err
    monkeypatch.setattr("torch.cuda.is_available", lambda: False)
    assert main(["serve", "--device", "cuda"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "torch sees no CUDA device" in err
    monkeypatch.setitem(sys.modules, "fastapi", None)      # as if it were not installed
    assert main(["serve"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "pip install visuotactile[serve]" in err
    with pytest.raises(InputError, match="max-body-mb must be above 0"):
        ServiceConfig(max_body_mb=0)
