"""The evaluation loop: records, resume after an interruption, scene resolution, summary."""

import json

import pytest

from stereonav.evaluation.runner import EPISODES_FILE, evaluate, read_records, resolve_scenes
from stereonav.evaluation.summary import summarize
from stereonav.expert import ExpertAgent

RES = (64, 48)


def test_resolve_scenes():
    assert len(resolve_scenes(["seen"])) == 5
    assert len(resolve_scenes(["novel"])) == 8
    assert resolve_scenes(["all", "apartment_0"]) == resolve_scenes(["all"])
    assert resolve_scenes(["procedural:office:7"]) == ["procedural:office:7"]


def test_expert_evaluation_resumes_after_interruption(tmp_path):
    out = tmp_path / "ev"
    first = evaluate(ExpertAgent, "expert", ["apartment_3"], 1, out, resolution=RES, progress=False)
    assert len(first) == 1 and first[0]["success"] and first[0]["collisions"] == 0
    # simulate a kill in the middle of writing the second record: a torn last line
    path = out / EPISODES_FILE
    with open(path, "a") as f:
        f.write('{"scene": "apartment_3", "episode_id": "001", "succ')
    assert len(read_records(path)) == 1
    calls = []

    def counting_agent():
        calls.append(1)
        return ExpertAgent()

    recs = evaluate(counting_agent, "expert", ["apartment_3"], 2, out, resolution=RES, progress=False)
    assert [r["episode_id"] for r in recs] == ["000", "001"]  # 000 kept, only 001 run
    lines = path.read_text().splitlines()
    assert len(lines) == 2 and all(json.loads(line)["method"] == "expert" for line in lines)
    assert recs[0] == first[0]
    # nothing left to do: a third call runs no episode
    again = evaluate(ExpertAgent, "expert", ["apartment_3"], 2, out, resolution=RES, progress=False)
    assert len(again) == 2

    assert all(r["end_on_collision"] is True and r["max_steps"] == 500 for r in recs)
    # resuming under other episode rules would mix two protocols in one file: refused
    from stereonav.errors import StereoNavError

    with pytest.raises(StereoNavError, match="end_on_collision"):
        evaluate(ExpertAgent, "expert", ["apartment_3"], 3, out, resolution=RES, progress=False, end_on_collision=False)

    s = summarize(recs)
    assert s["seen"]["SR"]["mean"] == pytest.approx(1.0)
    assert "novel" not in s and s["per_scene"]["apartment_3"]["SR"]["n"] == 2


def test_procedural_scene_episodes_are_sampled_from_the_name(tmp_path):
    recs = evaluate(ExpertAgent, "expert", ["procedural:cafe:11"], 2, tmp_path / "p", resolution=RES, progress=False)
    recs2 = evaluate(ExpertAgent, "expert", ["procedural:cafe:11"], 2, tmp_path / "q", resolution=RES, progress=False)
    assert [r["start"] for r in recs] == [r["start"] for r in recs2]
    assert all(r["success"] for r in recs)


def test_a_second_evaluation_into_the_same_folder_is_refused_and_the_records_kept(tmp_path):
    from stereonav.errors import StereoNavError
    from stereonav.evaluation.runner import exclusive_records

    out = tmp_path / "ev"
    evaluate(ExpertAgent, "expert", ["apartment_3"], 1, out, resolution=RES, progress=False)
    before = (out / EPISODES_FILE).read_bytes()
    built = []

    def agent():
        built.append(1)
        return ExpertAgent()

    # as if another process were evaluating there: its resume would replace the file under us
    with exclusive_records(out):
        with pytest.raises(StereoNavError, match="another process is evaluating into"):
            evaluate(agent, "expert", ["apartment_3"], 2, out, resolution=RES, progress=False)
    assert (out / EPISODES_FILE).read_bytes() == before and not built
    # once it is done, the evaluation resumes there
    recs = evaluate(agent, "expert", ["apartment_3"], 2, out, resolution=RES, progress=False)
    assert [r["episode_id"] for r in recs] == ["000", "001"] and built == [1]
