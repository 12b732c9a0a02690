"""Viewer in a real browser: headless Debian Chromium driven by playwright (software WebGL).

One viewer and one browser for the module (start-up is the slow part); each test opens its
own page, i.e. its own viewer session. The synthetic trial sits on a seat (its seat.json puts
the pan 11 cm under the mid-hip joint centre).
"""
from __future__ import annotations

import contextlib
import json
import tempfile
import time
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from skeletons import Subject

from _viewer_support import skinned_vertices
from viewer.session import TOUCH_DELAYS_S

CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
                 "--disable-gpu", "--no-first-run", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync"]
VIEWPORT = {"width": 1280, "height": 800}
#: the synthetic trial the browser plays
N_FRAMES, RATE_HZ = 60, 50.0
SUBJECT = Subject(1.80, 72.0, "male", name="S4")
#: a second trial, of another body: choosing it rebuilds the figure
OTHER = Subject(1.60, 55.0, "female", name="S5")
#: a pixel differs from the background when a channel differs by more than this
BACKGROUND_TOL = 12

pytestmark = [
    pytest.mark.browser,
    pytest.mark.slow,  # together > 30 s: headless Chromium with software WebGL
    pytest.mark.skipif(not CHROMIUM.exists(), reason="/usr/bin/chromium is not installed (apt-get install chromium)"),
]


def _seat_under_the_pelvis(folder: Path) -> None:
    """A seat.json (the pipeline's format) with the pan 11 cm under the trial's first mid-hip."""
    from posture.results import read_results

    trial = read_results(folder)
    sk = trial.skeleton
    hip = sk.frame_positions(trial.q[0], {"h": sk.joint_centre_frames["mid_hip"]})["h"]
    seat = {"schema": 1, "source": "estimated", "how": "a test seat under the pelvis.",
            "pan": {"point_m": [hip[0] + 0.05, 0.0, hip[2] - 0.11], "normal": [0.0, 0.0, 1.0], "length_m": 0.46,
                    "width_m": 0.48, "front_edge_m": [hip[0] + 0.33, 0.0, hip[2] - 0.11]},
            "backrest": {"point_m": [hip[0] - 0.16, 0.0, hip[2] + 0.25], "normal": [0.94, 0.0, 0.34],
                         "height_m": 0.55, "width_m": 0.46},
            "floor": None, "wheel": None}
    (folder / "seat.json").write_text(json.dumps(seat))


#: a third trial, T3, says the fit held its legs and neck (Anto's, a wheelchair trial without leg or head markers)
HELD_JOINTS = ["neck", "hip_l", "hip_r", "knee_l", "knee_r", "ankle_l", "ankle_r"]


def _hold(folder: Path, joints: list[str]) -> None:
    path = folder / "summary.json"
    path.write_text(json.dumps({**json.loads(path.read_text()), "held_joints": joints}))


@pytest.fixture(scope="module")
def viewer(tmp_path_factory: pytest.TempPathFactory, make_trial):
    from viewer.app import ViewerApp

    results = tmp_path_factory.mktemp("results")
    _seat_under_the_pelvis(make_trial(results / "T1", n_frames=N_FRAMES, rate_hz=RATE_HZ, subject=SUBJECT))
    make_trial(results / "T2", n_frames=N_FRAMES, rate_hz=RATE_HZ, subject=OTHER, seed=1)
    _hold(make_trial(results / "T3", n_frames=N_FRAMES, rate_hz=RATE_HZ, subject=SUBJECT, seed=2), HELD_JOINTS)
    # no image-based lighting: its first draw takes ~30 s in software WebGL
    app = ViewerApp(results, port=0, predict=False, environment_map=False).start()
    try:
        yield app
    finally:
        app.stop()


@pytest.fixture(scope="module")
def browser():
    sync_api = pytest.importorskip("playwright.sync_api")
    with tempfile.TemporaryDirectory() as profile, sync_api.sync_playwright() as p:
        ctx = p.chromium.launch_persistent_context(profile, executable_path=str(CHROMIUM), headless=True,
                                                   args=CHROMIUM_ARGS, viewport=VIEWPORT)
        try:
            yield ctx
        finally:
            ctx.close()


@contextlib.contextmanager
def open_session(viewer, browser):
    """A new page on the viewer: (page, its Session, seconds from goto to the first frame); closed after."""
    before = set(viewer.sessions)
    page = browser.new_page()
    try:
        t0 = time.perf_counter()
        page.goto(viewer.url)
        page.get_by_text("Frame 1 / ").wait_for(timeout=30_000)
        first_view_s = time.perf_counter() - t0
        deadline = time.perf_counter() + 10
        while not set(viewer.sessions) - before and time.perf_counter() < deadline:
            time.sleep(0.05)
        (cid,) = set(viewer.sessions) - before
        yield page, viewer.sessions[cid], first_view_s
    finally:
        page.close()


def screenshot(page) -> np.ndarray:
    import cv2

    png = page.screenshot()
    return cv2.cvtColor(cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)


def foreground_fraction(img: np.ndarray, box: tuple[int, int, int, int], background: np.ndarray) -> float:
    """Share of pixels in box (x0, y0, x1, y1) that differ from the background colour."""
    x0, y0, x1, y1 = box
    patch = img[y0:y1, x0:x1].astype(int)
    return float((np.abs(patch - background).max(axis=2) > BACKGROUND_TOL).mean())


def changed_fraction(a: np.ndarray, b: np.ndarray, box: tuple[int, int, int, int]) -> float:
    x0, y0, x1, y1 = box
    return float((np.abs(a[y0:y1, x0:x1].astype(int) - b[y0:y1, x0:x1].astype(int)).max(axis=2) > BACKGROUND_TOL).mean())


def wait_for(predicate, timeout_s: float = 10.0) -> bool:
    deadline = time.perf_counter() + timeout_s
    while time.perf_counter() < deadline:
        if predicate():
            return True
        time.sleep(0.05)
    return predicate()


def settle(session, seconds: float = 1.0) -> None:
    """Send what is queued and let SwiftShader draw it."""
    session.client.flush()
    time.sleep(seconds)


CENTRE = (VIEWPORT["width"] // 2 - 60, VIEWPORT["height"] // 2 - 60, VIEWPORT["width"] // 2 + 60, VIEWPORT["height"] // 2 + 60)
#: the 3-D view without the GUI panel on the right
VIEW = (0, 0, 900, VIEWPORT["height"])


def test_skinned_body_is_drawn_where_the_camera_looks(viewer, browser) -> None:
    with open_session(viewer, browser) as (page, session, first_view_s):
        print(f"\ntime to first view: {first_view_s:.2f} s (session built in {session.build_s:.2f} s)")
        assert first_view_s < 20.0  # software WebGL on a shared 2-core machine; ~2-5 s when idle
        body = session.trial_scene.figure.body
        assert body is not None and body.skin.handle.visible  # the skinned surface, not the capsules
        assert not any(n.visible for n in session.trial_scene.figure.manikin.nodes.values())
        settle(session)
        img = screenshot(page)
        background = np.median(img[VIEWPORT["height"] - 40:, 200:600].reshape(-1, 3), axis=0)
        # the camera looks just above the pelvis: the body fills the middle of the 3-D view
        assert foreground_fraction(img, CENTRE, background) > 0.4
        assert foreground_fraction(img, (20, 200, 140, 320), background) < 0.05
        # hide the surface: the same pixels turn to background (or seat), so they were the body
        body.show(False)
        settle(session)
        assert changed_fraction(img, screenshot(page), CENTRE) > 0.3
        body.show(True)


def test_body_height_in_the_scene_graph_is_the_subject_stature(viewer, browser) -> None:
    with open_session(viewer, browser) as (page, session, _):
        figure = session.trial_scene.figure
        figure.pose(pin.neutral(figure.skeleton.model))  # standing: the skeleton's reference posture
        settle(session, 0.5)
        standing = skinned_vertices(figure.body.skin.handle)  # what the browser skins, from the scene graph
        assert np.ptp(standing[:, 2]) == pytest.approx(SUBJECT.stature_m, abs=0.02)


def test_a_seated_trial_shows_its_seat_under_the_pelvis(viewer, browser) -> None:
    with open_session(viewer, browser) as (page, session, _):
        figure = session.trial_scene.figure
        pan = np.asarray(session.trial_scene.fixtures["seat_pan"].vertices)
        hip = figure.placed({"h": figure.skeleton.joint_centre_frames["mid_hip"]})["h"]
        assert pan[:, 0].min() < hip[0] < pan[:, 0].max() and pan[:, 1].min() < hip[1] < pan[:, 1].max()
        assert hip[2] - 0.12 < pan[:, 2].max() < hip[2] - 0.10
        # the body's buttocks rest on it: the lowest skin near the pelvis at most 4 cm above the pan's top
        skin = skinned_vertices(figure.body.skin.handle)
        near = (np.abs(skin[:, 0] - hip[0]) < 0.08) & (np.abs(skin[:, 1] - hip[1]) < 0.12)
        assert -0.02 < skin[near, 2].min() - pan[:, 2].max() < 0.04
        settle(session)
        with_seat = screenshot(page)
        for node in session.trial_scene.fixtures.values():
            node.visible = False
        settle(session)
        assert changed_fraction(with_seat, screenshot(page), VIEW) > 0.01  # the seat was drawn
        for node in session.trial_scene.fixtures.values():
            node.visible = True


def test_switching_views_removes_the_other_views_objects(viewer, browser) -> None:
    with open_session(viewer, browser) as (page, session, _):
        settle(session)
        trial_view = screenshot(page)
        page.get_by_role("button", name="Knowledge base").click()
        assert wait_for(lambda: session.kb_scene.visible and not session.trial_scene.visible, 30)
        assert wait_for(lambda: session.kb_scene.figure is not None
                        and "neutral seated posture" in session.panels.kb.info.content, 30)
        assert "steering_wheel" in session.kb_scene.fixtures  # the package belongs to this view
        settle(session, 1.5)
        kb_view = screenshot(page)
        assert changed_fraction(trial_view, kb_view, VIEW) > 0.05
        page.get_by_role("button", name="Trial").click()
        assert wait_for(lambda: session.trial_scene.visible and not session.kb_scene.visible)
        settle(session, 1.5)
        back = screenshot(page)
        # the trial's picture comes back and nothing of the package stays (the view was left as it was)
        assert changed_fraction(trial_view, back, VIEW) < 0.02


def test_the_camera_does_not_move_when_the_frame_changes(viewer, browser) -> None:
    with open_session(viewer, browser) as (page, session, _):
        camera = session.client.camera
        assert wait_for(lambda: camera.position is not None)
        time.sleep(0.5)
        before = (np.array(camera.position), np.array(camera.look_at))
        page.get_by_role("button", name="Play").click()
        assert wait_for(lambda: session.playback.frame >= N_FRAMES // 2, timeout_s=60)
        page.get_by_role("button", name="Pause").click()
        time.sleep(0.5)
        np.testing.assert_allclose(camera.position, before[0], atol=1e-6)
        np.testing.assert_allclose(camera.look_at, before[1], atol=1e-6)


def test_play_advances_the_frame_counter(viewer, browser) -> None:
    with open_session(viewer, browser) as (page, session, _):
        page.get_by_role("button", name="Play").click()
        # the last frame is reached and shown in the browser (the speed is the benchmark row viewer_playback_share)
        assert wait_for(lambda: session.playback.frame >= N_FRAMES - 1, timeout_s=60)
        page.get_by_text(f"Frame {N_FRAMES} / {N_FRAMES}").wait_for(timeout=10_000)
        page.get_by_role("button", name="Step back").click()
        page.get_by_text(f"Frame {N_FRAMES - 1} / {N_FRAMES}").wait_for(timeout=10_000)


def test_stature_slider_changes_the_mesh(viewer, browser) -> None:
    with open_session(viewer, browser) as (page, session, _):
        page.get_by_role("button", name="Knowledge base").click()
        # the first body is shown once it is posed (``showing`` is set after the pose, under the session's lock)
        assert wait_for(lambda: session.showing.startswith("body ") and session.kb_scene.figure.body is not None, 120)
        with session.lock:
            before = skinned_vertices(session.kb_scene.figure.body.skin.handle)
        thumb = page.locator('[role=slider][aria-valuemin="1.4"][aria-valuemax="2.1"]')  # the stature slider
        thumb.focus()
        thumb.press("End")  # to the tallest body, 2.10 m
        # the posture is complete when the session says it shows it (set after the pose)
        # (under a load of 10+ on 2 cores the new body's shape fit takes tens of seconds: a generous bound)
        assert wait_for(lambda: session.showing.startswith("body 2.10 m"), 120)
        with session.lock:
            body = session.kb_scene.figure.body
            after = skinned_vertices(body.skin.handle)
        assert body.shape.stature_m == pytest.approx(2.10, abs=0.01)
        assert "Body surface" in page.inner_text("body")  # the page was not blanked by the new body (a walkthrough)
        # 0.35 m taller standing; seated, from the feet to the head top, by most of it
        assert 0.15 < np.ptp(after[:, 2]) - np.ptp(before[:, 2]) < 0.35
        assert len(after) == len(before)  # the same mesh, reshaped


def page_alive(page, errors: list[str]) -> bool:
    """The viser page still draws its GUI: a client crash (a JavaScript error) leaves it blank."""
    return not errors and "Body surface" in page.inner_text("body")


def test_choosing_another_trial_draws_its_body_and_the_page_stays(viewer, browser) -> None:
    """Choosing another trial rebuilds the figure. Removing the old skinned mesh crashed viser 1.1.1's page
    (blank, 'Cannot read properties of null (reading 'remove')'; a walkthrough, 15 switches of 15): the
    view now rebinds its meshes to the new body (``SkinnedBody.rebind``)."""
    names = [e.folder.name for e in viewer.source.entries]
    with open_session(viewer, browser) as (page, session, _):
        errors: list[str] = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        settle(session)
        first = session.trial.name
        for name, subject in (("T2", OTHER), ("T1", SUBJECT), ("T2", OTHER)):
            session.load_trial(names.index(name))  # what the Trial picker does
            settle(session, 2.0)
            assert wait_for(lambda: page_alive(page, errors), 10), (name, errors, page.inner_text("body")[:200])
            figure = session.trial_scene.figure
            assert figure.body is not None and figure.body.shape.subject.stature_m == subject.stature_m
            with session.lock:
                figure.pose(pin.neutral(figure.skeleton.model))
            settle(session, 0.5)
            standing = skinned_vertices(figure.body.skin.handle)
            assert np.ptp(standing[:, 2]) == pytest.approx(subject.stature_m, abs=0.02)
            img = screenshot(page)
            background = np.median(img[VIEWPORT["height"] - 40:, 200:600].reshape(-1, 3), axis=0)
            assert foreground_fraction(img, CENTRE, background) > 0.2  # a body is drawn
        session.load_trial(names.index(first))


def steady_screenshot(page, tries: int = 12) -> np.ndarray:
    """A screenshot once two taken 0.5 s apart agree (SwiftShader under load draws late)."""
    last = screenshot(page)
    for _ in range(tries):
        time.sleep(0.5)
        now = screenshot(page)
        if np.array_equal(now, last):
            break
        last = now
    return last


def test_another_trials_body_is_posed_in_the_browser_without_a_step(viewer, browser) -> None:
    """A walkthrough: after choosing another trial its subject stood at the bind pose until 'Step forward'.
    viser 1.1.1's client makes the rebound meshes' new bones at the bind pose when it renders the new props and
    applies bone poses only on a later bone message, so the pose sent with the props was spent on the old bones
    (``SkinnedBody.touch``). The view as switched must be the view posed again by stepping there and back: on
    the old code 4.4 % of the view's pixels differ (standing against seated); drawn late, under 1.1 %."""
    names = [e.folder.name for e in viewer.source.entries]
    with open_session(viewer, browser) as (page, session, _):
        settle(session)
        first = session.trial.name
        for name in [n for n in ("T2", "T1") if n != first] + [first]:
            session.load_trial(names.index(name))  # what the Trial picker does
            settle(session, TOUCH_DELAYS_S[2] + 1.0)  # the later touches are for slower browsers than this one
            switched = steady_screenshot(page)[:, :VIEW[2]]
            session.show_frame(1)
            settle(session, 0.5)
            session.show_frame(0)
            settle(session, 1.0)
            reposed = steady_screenshot(page)[:, :VIEW[2]]
            moved = (np.abs(switched.astype(int) - reposed.astype(int)).max(axis=2) > BACKGROUND_TOL).mean()
            assert moved < 0.02, (name, moved)  # the body as switched is the posed body


def test_a_new_body_in_the_knowledge_base_view_is_posed_without_a_step(viewer, browser) -> None:
    """A walkthrough: after a change of stature the Knowledge-base view's body stood at its bind pose beside the
    seat (its skeleton seated), for good: the view re-poses nothing per frame, and a browser slower to render the
    new meshes than the last touch (4 s then) kept the pose spent on the old bones; touches now go on to 60 s.
    The view as changed must be the view posed again by a touch. Here the browser draws a new body within 4 s,
    so this passes on the old delays too: it guards the behaviour, it does not reproduce the slow page."""
    with open_session(viewer, browser) as (page, session, _):
        page.get_by_role("button", name="Knowledge base").click()
        assert wait_for(lambda: session.showing.startswith("body ") and session.kb_scene.figure.body is not None, 120)
        for stature, mass, sex in ((1.60, 55.0, "male"), (1.60, 55.0, "female")):  # another shape, another sex's mesh
            session.show_body(stature, mass, sex)  # what the panel's boxes and sex choice do
            assert wait_for(lambda: session.showing.startswith(f"body {stature:.2f} m {mass:.1f} kg"), 120)
            settle(session, TOUCH_DELAYS_S[3] + 2.0)
            changed = steady_screenshot(page)[:, :VIEW[2]]
            with session.lock:
                session.kb_scene.figure.body.touch()
            settle(session, 1.0)
            touched = steady_screenshot(page)[:, :VIEW[2]]
            moved = (np.abs(changed.astype(int) - touched.astype(int)).max(axis=2) > BACKGROUND_TOL).mean()
            assert moved < 0.02, (sex, moved)  # the body as changed is the posed body


def test_each_browser_has_its_own_playback(viewer, browser) -> None:
    with open_session(viewer, browser) as (page_a, a, _):
        with open_session(viewer, browser) as (_, b, _):
            page_a.get_by_role("button", name="Step forward").click()
            assert wait_for(lambda: a.playback.frame == 1)
            assert b.playback.frame == 0 and "Frame 1 / " in b.panels.trial.counter.content
            n = len(viewer.sessions)
        assert wait_for(lambda: len(viewer.sessions) == n - 1)  # closing a browser frees its state
        assert b.closed


def test_png_glb_and_mp4_exports_of_the_skinned_manikin(viewer, browser, tmp_path: Path) -> None:
    import cv2
    import trimesh

    from viewer import export

    with open_session(viewer, browser) as (page, session, _):
        settle(session)
        name, png = export.for_session(session, "png")
        img = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)
        assert name == "T1.png" and img.shape == (*export.RENDER_HW, 3)
        h, w = export.RENDER_HW
        centre = img[h // 2 - 40:h // 2 + 40, w // 2 - 40:w // 2 + 40].astype(int)
        assert (np.abs(centre - img[5, 5].astype(int)).max(axis=2) > BACKGROUND_TOL).mean() > 0.4
        frames, fps = export.trial_frames(session, max_frames=4)
        assert len(frames) == 4 and fps == pytest.approx(RATE_HZ / 15)
        assert not np.array_equal(frames[0], frames[2])  # the knees moved between them
        path = export.write_mp4(tmp_path / "T1.mp4", frames, fps)
        cap = cv2.VideoCapture(str(path))
        assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == 4
        cap.release()
        # the GUI button sends the posed figure to the browser as a download (recorded on the way)
        sent, send = [], session.client.send_file_download
        session.client.send_file_download = lambda name, data, **kw: (sent.append((name, data)), send(name, data, **kw))
        page.get_by_text("Export").click()
        page.get_by_role("button", name="GLB of the manikin").click()
        assert wait_for(lambda: bool(sent)), session.panels.export.info.content
        assert sent[0][0] == "T1.glb" and sent[0][1][:4] == b"glTF"
        loaded = trimesh.load(trimesh.util.wrap_as_stream(sent[0][1]), file_type="glb", force="scene")
        assert "body_surface" in loaded.graph.nodes_geometry and "thigh_l" in loaded.graph.nodes_geometry
        assert wait_for(lambda: "Sent T1.glb" in session.panels.export.info.content), session.panels.export.info.content


def test_held_segments_are_drawn_apart_in_the_browser(viewer, browser) -> None:
    """A walkthrough: held legs were drawn like measured ones. T3's held legs and head are drawn grey and
    see-through (the per-segment copy of the surface): drawn as measured instead, the legs' and head's pixels
    change, and the page stays alive."""
    from viewer.scene import HELD_RGB

    names = [e.folder.name for e in viewer.source.entries]
    with open_session(viewer, browser) as (page, session, _):
        errors: list[str] = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        session.load_trial(names.index("T3"))  # what the Trial picker does
        figure = session.trial_scene.figure
        assert figure.held == {"head", "thigh_l", "thigh_r", "shank_l", "shank_r", "foot_l", "foot_r"}
        assert tuple(figure.body.comfort["shank_l"].handle.color) == HELD_RGB
        settle(session, TOUCH_DELAYS_S[2] + 1.0)
        held = steady_screenshot(page)[:, :VIEW[2]]
        with session.lock:
            figure.set_held(frozenset())  # drawn as if measured
        settle(session, 1.5)
        measured = steady_screenshot(page)[:, :VIEW[2]]
        changed = (np.abs(held.astype(int) - measured.astype(int)).max(axis=2) > BACKGROUND_TOL).mean()
        assert changed > 0.008, changed  # legs and head: 2 % of the view here
        assert page_alive(page, errors), errors
        print(f"\nheld versus measured: {changed:.1%} of the view's pixels")
        session.load_trial(names.index("T1"))

