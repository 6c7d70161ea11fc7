"""The 3D page: self-contained, geometry of the chain, bad input; opened in headless Chromium."""

from __future__ import annotations

import io
import math
import os
import re
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from bioloid.dynamics import PlanarChain
from bioloid.errors import InputError
from bioloid.robots import load_chain_robot
from bioloid.viz.html import _HALF_WIDTH, figure, write_html

from ._cdp import Browser, find_chromium
from .conftest import make_traj


def test_page_is_one_self_contained_file(tmp_path: Path, swing) -> None:
    from plotly.offline import get_plotlyjs, get_plotlyjs_version

    out = write_html(swing, tmp_path / "swing.html")
    page = out.read_text(encoding="utf-8")
    # plotly.js is embedded, as shipped in the installed package; no script or style is
    # loaded from elsewhere (the browser test also checks that nothing is requested)
    assert f"plotly.js v{get_plotlyjs_version()}" in page
    assert get_plotlyjs()[:2000] in page
    assert not re.search(r"<script[^>]+src=", page), "a script is loaded from elsewhere"
    assert not re.search(r"<link[^>]+href=", page)
    assert os.listdir(tmp_path) == ["swing.html"]
    assert "<title>bioloid gymnast viz-test (1.00 s)</title>" in page


def test_frames_draw_the_planar_chain(swing) -> None:
    fig = figure(swing, max_frames=25)
    assert 20 <= len(fig.frames) <= 25
    chain = PlanarChain(load_chain_robot("gymnast").view("real"))
    for fr in (fig.frames[0], fig.frames[len(fig.frames) // 2], fig.frames[-1]):
        k = int(np.argmin(np.abs(swing.t - float(fr.name))))
        pts = chain.joint_positions(swing.q[k])
        cogs = chain.com_positions(swing.q[k])
        for i in range(3):  # link i: a frame from joint i to joint i + 1, across the bar
            xs = np.array([v for v in fr.data[i].x if v is not None], dtype=float)
            zs = np.array([v for v in fr.data[i].z if v is not None], dtype=float)
            ys = np.array([v for v in fr.data[i].y if v is not None], dtype=float)
            assert_allclose(xs[:2], pts[i : i + 2, 0], atol=1e-12)
            assert_allclose(zs[:2], pts[i : i + 2, 1], atol=1e-12)
            assert_allclose(np.unique(np.abs(ys)), [_HALF_WIDTH])
            # the drawn link is as long as the link (rigid)
            length = math.hypot(xs[1] - xs[0], zs[1] - zs[0])
            assert length == pytest.approx(load_chain_robot("gymnast").links[i].length, abs=1e-12)
        assert_allclose(fr.data[4].x, cogs[:, 0], atol=1e-12)
        assert_allclose(fr.data[4].z, cogs[:, 1], atol=1e-12)
    # the 2D plots carry every sample, not the frames only
    q1 = next(tr for tr in fig.data if tr.name == "q1 hands")
    assert_allclose(q1.y, swing.q[:, 0])
    titles = [fig.layout[a].title.text for a in ("yaxis", "yaxis2", "yaxis3")]
    assert titles == ["angle (rad)", "rate (rad/s)", "torque (N·m)"]
    assert len(fig.layout.sliders[0].steps) == len(fig.frames)
    assert [b.label for b in fig.layout.updatemenus[0].buttons] == ["▶ play", "❚❚ pause"]


@pytest.mark.parametrize("name", ["swing.htm.txt", "swing.pdf", "swing"])
def test_bad_suffix_is_refused(tmp_path: Path, swing, name: str) -> None:
    with pytest.raises(InputError, match=r"unsupported page format .* expected \.html"):
        write_html(swing, tmp_path / name)
    assert os.listdir(tmp_path) == []


def test_unwritable_folder_is_named(tmp_path: Path, swing) -> None:
    target = tmp_path / "missing" / "swing.html"
    with pytest.raises(InputError, match=r"cannot write .*swing\.html: folder .*missing"):
        write_html(swing, target)
    assert not (tmp_path / "missing").exists()


def test_failure_leaves_no_partial_file_and_keeps_the_old(tmp_path: Path, swing) -> None:
    out = tmp_path / "swing.html"
    out.write_text("old page", encoding="utf-8")
    bad = make_traj(robot="humanoid")
    with pytest.raises(InputError, match="planar chain robots"):
        write_html(bad, out)
    assert out.read_text(encoding="utf-8") == "old page"
    assert os.listdir(tmp_path) == ["swing.html"]


# --------------------------------------------------------------------------- the browser


def _scene_pixels(png: bytes, box: tuple[int, int, int, int]) -> np.ndarray:
    from PIL import Image

    img = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=int)
    x0, y0, x1, y1 = box
    return img[y0:y1, x0:x1]


def _link_mask(pix: np.ndarray, hex_colour: str, tol: int = 45) -> np.ndarray:
    rgb = np.array([int(hex_colour[i : i + 2], 16) for i in (1, 3, 5)])
    return np.abs(pix - rgb).max(axis=-1) < tol


@pytest.mark.browser
@pytest.mark.slow
def test_page_in_headless_chromium(tmp_path: Path) -> None:
    exe = find_chromium()
    if exe is None:
        pytest.fail("chromium is not installed: run `make browser` (apt-get install chromium)")
    # from leaning 0.5 rad towards -x to 0.5 rad towards +x
    traj = make_traj(duration=2.0, lean0=0.5, lean1=-0.5)
    page = write_html(traj, tmp_path / "swing.html", max_frames=41)
    browser = Browser(exe, tmp_path / "profile")
    try:
        browser.send("Page.enable")
        browser.send("Network.enable")
        browser.send(
            "Network.emulateNetworkConditions",
            offline=True,
            latency=0,
            downloadThroughput=-1,
            uploadThroughput=-1,
        )
        browser.send("Page.navigate", url=page.as_uri())
        browser.wait_for(
            "!!(window.Plotly && document.querySelector('#bioloid-view')"
            " && document.querySelector('#bioloid-view')._fullLayout"
            " && document.querySelector('.slider-rail-rect')"
            " && document.querySelector('#bioloid-view canvas'))"
        )
        # the 3D scene's box on the page
        box = browser.evaluate(
            "(() => { const gd = document.querySelector('#bioloid-view');"
            " const s = gd._fullLayout.scene._scene.container.getBoundingClientRect();"
            " return [s.left, s.top, s.right, s.bottom].map(Math.round); })()"
        )
        x0, y0, x1, y1 = box
        assert x1 - x0 > 300 and y1 - y0 > 300, box
        browser.evaluate("new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")
        before = _scene_pixels(browser.screenshot(), tuple(box))
        masks0 = {c: _link_mask(before, c) for c in ("#d62728", "#ff7f0e", "#1f77b4")}
        for c, m in masks0.items():  # arms, torso, legs are drawn
            assert m.sum() > 150, f"link colour {c} covers only {m.sum()} pixels"

        # move the slider with a real mouse click at 90 % of its rail
        rail = browser.evaluate(
            "(() => { const r = document.querySelector('.slider-rail-rect')"
            ".getBoundingClientRect(); return [r.left, r.top, r.width, r.height]; })()"
        )
        browser.click(rail[0] + 0.9 * rail[2], rail[1] + rail[3] / 2)
        active = browser.wait_for(
            "document.querySelector('#bioloid-view')._fullLayout.sliders[0].active || 0"
        )
        traj_steps = browser.evaluate(
            "document.querySelector('#bioloid-view')._fullLayout.sliders[0].steps.map(s => s.label)"
        )
        n_steps = len(traj_steps)
        assert abs(active - 0.9 * (n_steps - 1)) <= 2, (active, n_steps)
        shown = browser.wait_for(
            "(() => { const gd = document.querySelector('#bioloid-view');"
            " return gd._fullLayout.sliders[0].currentvalue.visible"
            " && Array.from(document.querySelectorAll('.slider-label'))"
            ".map(e => e.textContent).find(s => s.startsWith('t = ')); })()"
        )
        assert shown == f"t = {traj_steps[active]} s"
        browser.evaluate(
            "new Promise(r => setTimeout(() => requestAnimationFrame("
            "() => requestAnimationFrame(r)), 300))"
        )
        after = _scene_pixels(browser.screenshot(), tuple(box))
        requests = [
            e["params"]["request"]["url"]
            for e in browser.events
            if e.get("method") == "Network.requestWillBeSent"
        ]
    finally:
        browser.close()

    # the page needed nothing but itself (data: and blob: URLs are made by the page)
    assert requests and requests[0] == page.as_uri()
    assert [u for u in requests if not u.startswith(("file:", "data:", "blob:"))] == []
    changed = (np.abs(after - before).max(axis=-1) > 40).mean()
    assert changed > 0.002, f"only {changed:.4%} of the scene changed"
    # the robot swung from the -x side to the +x side: its pixels moved right on screen
    legs0, legs1 = masks0["#1f77b4"], _link_mask(after, "#1f77b4")
    cx0 = np.nonzero(legs0)[1].mean()
    cx1 = np.nonzero(legs1)[1].mean()
    assert cx1 - cx0 > 20, (cx0, cx1)


def test_title_tells_the_outcome(swing) -> None:
    from bioloid.simulation.trajectory import Trajectory

    done = Trajectory(
        t=swing.t,
        q=swing.q,
        qd=swing.qd,
        u=swing.u,
        u_cmd=swing.u_cmd,
        joint_names=swing.joint_names,
        actuated=swing.actuated,
        meta={"scenario": "deadzone", "reason": "fell at 0.52 s"},
    )
    assert figure(done).layout.title.text.startswith("gymnast: deadzone (fell at 0.52 s)")


def test_frames_have_distinct_names_at_any_sample_rate() -> None:
    traj = make_traj(duration=0.002, dt=1e-7)  # 20001 samples, 0.1 µs apart
    fig = figure(traj, max_frames=50)
    names = [fr.name for fr in fig.frames]
    assert len(names) == len(set(names)) == len(fig.layout.sliders[0].steps)
    assert 40 <= len(names) <= 50
    assert [float(n) for n in names] == sorted(float(n) for n in names)
    labels = [st.label for st in fig.layout.sliders[0].steps]
    assert len(set(labels)) == len(labels)  # the slider's labels tell the frames apart
    coarse = [st.label for st in figure(make_traj(), max_frames=50).layout.sliders[0].steps]
    assert all(re.fullmatch(r"\d\.\d\d", lb) for lb in coarse)  # 10 ms apart: 2 decimals
