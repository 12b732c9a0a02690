"""kb build's refusal of an empty build names the trials it skipped and why (walkthrough 8, section 5: four
finished walking trials were "4 skipped ... Pass folders of finished trials of this task", the reason, no seated
frame, known to kb.builder.collect but not printed)."""
from __future__ import annotations

import re

import pytest

import kb
from skeletons.errors import KnowledgeBaseError
from _cohort import cohort_bodies, set_summary, truth, write_trial


def write_trials(root, n: int, *, seated_frames: int = 0, task: str = "walking", seed: int = 8) -> list[str]:
    """``n`` finished trials of ``task`` under ``root`` (``seated_frames`` 0: walking, standing); their folder names."""
    names = []
    for body in cohort_bodies(n, seed=seed).itertuples():
        folder = root / f"{body.name}_{task}"
        values = {k: float(v) for k, v in truth(body.stature_m, body.mass_kg, body.sex).items()}
        write_trial(folder, body.name, body.sex, body.stature_m, body.mass_kg, values, trial="walk")
        set_summary(folder, seated_frames=seated_frames, task=task)
        names.append(folder.name)
    return names


def test_trials_without_a_seated_frame_are_named_and_the_reason_said(tmp_path):
    names = write_trials(tmp_path / "walking", 5)
    with pytest.raises(KnowledgeBaseError) as err:
        kb.build([tmp_path / "walking"], tmp_path / "kb.sqlite", task="walking", include_poor=True)
    text = str(err.value)
    assert "\n" not in text
    assert text.startswith(f"{tmp_path / 'kb.sqlite'}: no trial to store (5 results folder(s) found, 5 skipped, 0 left "
                           "out); an empty knowledge base is not written. Skipped: ")
    # a few named, then how many more; the reason in a few words, and what the knowledge base holds
    assert f"Skipped: {', '.join(sorted(names)[:3])} and 2 more have no seated frame (summary.json seated_frames=0): the " \
           "knowledge base holds seated postures, and walking or standing trials have none. " in text
    # the fix is one that works: not 'Pass folders of finished trials of this task' (they were finished and of it)
    assert text.endswith("Pass folders of trials with seated frames (driving, sitting, sit-to-stand).")
    assert not (tmp_path / "kb.sqlite").exists()


def test_other_reasons_are_named_beside_the_seated_one_and_trials_of_other_tasks_counted(tmp_path, capsys):
    from posture.cli import main

    write_trials(tmp_path / "res", 1)
    write_trials(tmp_path / "res", 2, seated_frames=5, task="wheelchair", seed=9)
    broken = tmp_path / "res" / "broken"
    broken.mkdir()
    (broken / "summary.json").write_text("{")
    with pytest.raises(KnowledgeBaseError) as err:
        kb.build([tmp_path / "res"], tmp_path / "kb.sqlite", task="walking")
    text = str(err.value)
    assert re.search(r"Skipped: \w+_walking has no seated frame \(summary\.json seated_frames=0\): the knowledge base "
                     r"holds seated postures, and walking or standing trials have none; broken \(not valid JSON "
                     r"\(JSONDecodeError: .*\)\)\. Left out ", text), text
    assert "Left out 2 trial(s) of other tasks: 'wheelchair' (2 trials). " in text
    assert text.endswith("Pass folders of finished trials of this task.")
    # on the command line: the same one line, exit 2
    assert main(["kb", "build", str(tmp_path / "res"), "--out", str(tmp_path / "kb.sqlite"), "--task", "walking"]) == 2
    assert capsys.readouterr().err == f"posture: {text}\n"


def test_a_predicted_posture_is_named_as_one_not_as_a_damaged_trial(tmp_path):
    """``posture predict --out`` now writes status 'predicted' (no capture, no quality gate); kb build said it was
    not one of ok, poor, failed and to rerun 'posture process' on it, which has no capture to run on."""
    names = write_trials(tmp_path / "mixed", 1, seated_frames=100, task="driving")
    set_summary(tmp_path / "mixed" / names[0], status="predicted")
    with pytest.raises(KnowledgeBaseError) as err:
        kb.build([tmp_path / "mixed"], tmp_path / "kb.sqlite", task="driving", include_poor=True)
    text = str(err.value)
    assert "a predicted posture ('posture predict'), not a measured trial" in text
    assert "is not one of ok, poor, failed" not in text


def test_skips_are_grouped_by_their_code_not_by_how_their_words_begin(tmp_path):
    """kb.builder told a trial without a seated frame by its reason's text (``why.startswith('no seated frame in
    this trial')``); read_trial's refusal now carries a code (``SkipCode``), and a reason without one keeps its own
    words even when they begin alike."""
    from pathlib import Path

    from kb.builder import SkipCode, Skipped, _skipped_names, collect

    [walking] = write_trials(tmp_path / "res", 1)
    broken = tmp_path / "res" / "broken"
    broken.mkdir()
    (broken / "summary.json").write_text("{")
    skipped = collect([tmp_path / "res"]).skipped
    assert {s.folder.name: s.code for s in skipped} == {"broken": SkipCode.OTHER, walking: SkipCode.NO_SEATED_FRAME}
    alike = Skipped(Path("x"), "x: no seated frame in this trial's plate file. Export it again.", SkipCode.OTHER)
    assert _skipped_names([alike]) == "Skipped: x (no seated frame in this trial's plate file). "
    coded = Skipped(Path("y"), "y: any words", SkipCode.NO_SEATED_FRAME)
    assert _skipped_names([coded, alike]) == (
        "Skipped: y has no seated frame (summary.json seated_frames=0): the knowledge base holds seated postures, and "
        "walking or standing trials have none; x (no seated frame in this trial's plate file). ")
