"""Checkpoints are data, checked before use: `--resume` refuses (one line, exit status 2,
nothing run) a checkpoint of other inputs, a damaged or truncated one, and any file in
OUT/checkpoints/ evpowertrain did not write, without opening it; a run cut short and resumed
writes the very bytes of the uninterrupted run."""

import filecmp
import hashlib
import io
import json
import pickle
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from forgery import (
    TINY,
    arrays_of,
    checked,
    copy_run,
    forged,
    refused,
    tiny_study,
    write_map,
)

from evpowertrain.cli import run
from evpowertrain.errors import EvptError
from evpowertrain.optimisation.nsga2 import optimise
from evpowertrain.optimisation.run import fingerprint, run_optimisations
from evpowertrain.optimisation.study import load_study
from evpowertrain.workflow import run_study


def test_a_checkpoint_holds_no_pickle(finished):
    _, out = finished
    files = sorted((out / "checkpoints").iterdir())
    assert [f.name for f in files] == ["unladen__IWM-SA.ckpt", "unladen__SM-SA.ckpt"]
    for path in files:
        line, payload = path.read_bytes().split(b"\n", 1)
        header = json.loads(line)  # plain JSON: strings and counts
        assert set(header) == {
            "format",
            "fingerprint",
            "generation",
            "payload_bytes",
            "payload_sha256",
        }
        assert header["format"] == "evpowertrain.checkpoint/2" and header["generation"] == 4
        assert header["payload_sha256"] == hashlib.sha256(payload).hexdigest()
        with np.load(io.BytesIO(payload), allow_pickle=False) as npz:
            arrays = {k: npz[k] for k in npz.files}
        assert arrays["pop_x"].shape[0] == 10 and arrays["history_generation"].tolist() == [
            1,
            2,
            3,
            4,
        ]
        assert all(a.dtype.kind in "fiu" for a in arrays.values())  # no object arrays


def test_the_same_run_writes_the_same_checkpoint_bytes(finished, tmp_path):
    study_file, out = finished
    assert run(["optimise", str(study_file), "--out", str(tmp_path / "again")]) == 0
    for name in ("unladen__SM-SA.ckpt", "unladen__IWM-SA.ckpt"):
        again = tmp_path / "again" / "checkpoints" / name
        assert filecmp.cmp(out / "checkpoints" / name, again, shallow=False)


def test_a_run_cut_short_and_resumed_writes_the_uninterrupted_bytes(finished, tmp_path):
    study_file, whole = finished
    cut = tmp_path / "cut"

    class Killed(Exception):
        pass

    def stop(case, topo, progress):  # half-way, in the second run's turn (in lockstep)
        if topo == "IWM-SA" and progress.generation == 2:
            raise Killed

    with pytest.raises(Killed):
        run_study(load_study(study_file), cut, on_generation=stop)  # as evpt optimise
    assert not (cut / "fronts.csv").exists()
    assert run(["optimise", str(study_file), "--out", str(cut), "--resume"]) == 0
    for name in ("fronts.csv", "hypervolume.csv"):
        assert filecmp.cmp(whole / name, cut / name, shallow=False), name


def _every(n: int, generations: int = 7) -> str:
    return TINY.replace("generations = 4", f"generations = {generations}").replace(
        "checkpoint_every = 1", f"checkpoint_every = {n}"
    )


def _header_generation(path: Path) -> int:
    return json.loads(path.read_bytes().split(b"\n", 1)[0])["generation"]


def test_checkpoints_every_n_generations_and_after_the_last(tmp_path):
    study = load_study(tiny_study(tmp_path, study_text=_every(3)))
    seen = {}

    def watch(case, topo, progress):  # the checkpoint on disk as each generation ends
        path = tmp_path / "out" / "checkpoints" / f"unladen__{topo}.ckpt"
        seen[(topo, progress.generation)] = _header_generation(path) if path.exists() else None

    run_optimisations(study, tmp_path / "out", on_generation=watch)
    for topo in ("SM-SA", "IWM-SA"):  # written after generations 3, 6 and 7 (the last)
        assert [seen[(topo, g)] for g in range(1, 8)] == [None, None, 3, 3, 3, 6, 7]


@pytest.mark.parametrize(
    ("every", "killed_in", "left"),
    [(3, ("IWM-SA", 5), [3, 3]), (3, ("SM-SA", 6), [3, 6]), (50, ("IWM-SA", 5), [])],
)
def test_a_run_killed_between_checkpoints_resumes_to_the_uninterrupted_bytes(
    tmp_path, every, killed_in, left
):
    """Interval 3 of 7 generations: killed in generation 5, after the checkpoints of
    generation 3, the resumed runs make generations 4 and 5 again and end in the very files
    of the uninterrupted run, and of a run checkpointing every generation (the interval
    changes nothing a run computes). Killed between the two runs' checkpoints of generation
    6, the runs resume 3 generations apart and still end in those files. Interval 50: only
    the last generation is checkpointed, so the kill loses it all and the runs start again."""
    whole_file = tiny_study(tmp_path / "whole", study_text=_every(every))
    every_one = tiny_study(tmp_path / "one", study_text=_every(1))
    cut_file = tiny_study(tmp_path / "cut", study_text=_every(every))
    for study_file in (whole_file, every_one):
        assert run(["optimise", str(study_file), "--out", str(study_file.parent / "out")]) == 0

    class Killed(Exception):
        pass

    def stop(case, topo, progress):
        if (topo, progress.generation) == killed_in:
            raise Killed

    cut = cut_file.parent / "out"
    with pytest.raises(Killed):
        run_study(load_study(cut_file), cut, on_generation=stop)
    written = sorted((cut / "checkpoints").glob("*.ckpt"))  # IWM-SA's, then SM-SA's
    assert [_header_generation(p) for p in written] == left
    assert run(["optimise", str(cut_file), "--out", str(cut), "--resume"]) == 0
    checkpoints = [f"checkpoints/unladen__{topo}.ckpt" for topo in ("SM-SA", "IWM-SA")]
    for name in ("fronts.csv", "hypervolume.csv", *checkpoints):
        for done in (whole_file.parent / "out", every_one.parent / "out"):
            assert filecmp.cmp(done / name, cut / name, shallow=False), (name, done)


def test_a_run_resumes_under_another_checkpoint_interval(tmp_path):
    """The interval is not in the run's fingerprint: checkpoints of a run every 2 generations,
    killed after generation 5, resume every 3 and end in the uninterrupted run's files."""
    whole = tiny_study(tmp_path / "whole", study_text=_every(2))
    assert run(["optimise", str(whole), "--out", str(tmp_path / "whole" / "out")]) == 0
    cut_file = tiny_study(tmp_path / "cut", study_text=_every(2))

    class Killed(Exception):
        pass

    def stop(case, topo, progress):
        if topo == "IWM-SA" and progress.generation == 5:
            raise Killed

    with pytest.raises(Killed):
        run_study(load_study(cut_file), tmp_path / "cut" / "out", on_generation=stop)
    cut_file.write_text(_every(3))
    resumed = load_study(cut_file)
    assert resumed.algorithm.checkpoint_every == 3
    assert fingerprint(resumed, resumed.cases[0], "SM-SA") == fingerprint(
        load_study(whole), resumed.cases[0], "SM-SA"
    )
    assert run(["optimise", str(cut_file), "--out", str(tmp_path / "cut" / "out"), "--resume"]) == 0
    for name in ("fronts.csv", "hypervolume.csv"):
        assert filecmp.cmp(
            tmp_path / "whole" / "out" / name, tmp_path / "cut" / "out" / name, shallow=False
        )


def test_resume_refuses_a_checkpoint_after_the_map_file_changed(finished, tmp_path, capsys):
    study_file, out = copy_run(finished, tmp_path)
    write_map(study_file.parent, loss_factor=1.01)
    err = refused(study_file, out, capsys)
    assert "unladen__SM-SA.ckpt: written by a different study or settings" in err
    assert "delete it or run without --resume" in err


class _Marker:
    """Unpickling this creates `path`: a stand-in for code planted in a pickle."""

    def __init__(self, path: Path):
        self.path = path

    def __reduce__(self):
        return (Path.touch, (self.path,))


@pytest.mark.parametrize("name", ["evil.pkl", "unladen__SM-SA.pkl", "notes.txt"])
def test_resume_refuses_a_planted_file_without_opening_it(finished, tmp_path, capsys, name):
    study_file, out = copy_run(finished, tmp_path)
    marker = tmp_path / "ran"
    pickle.loads(pickle.dumps(_Marker(marker)))  # the pickle does run code when loaded
    assert marker.exists()
    marker.unlink()
    (out / "checkpoints" / name).write_bytes(pickle.dumps(_Marker(marker)))
    err = refused(study_file, out, capsys)
    assert f"{name} is not a checkpoint evpowertrain writes (not opened)" in err
    assert not marker.exists()


def test_resume_refuses_a_pickle_under_a_checkpoints_name(finished, tmp_path, capsys):
    study_file, out = copy_run(finished, tmp_path)
    marker = tmp_path / "ran"
    (out / "checkpoints" / "unladen__SM-SA.ckpt").write_bytes(pickle.dumps(_Marker(marker)))
    err = refused(study_file, out, capsys)
    assert "unladen__SM-SA.ckpt: " in err and "not a checkpoint" in err
    assert not marker.exists()


def test_resume_refuses_a_folder_or_link_in_the_checkpoints_folder(finished, tmp_path, capsys):
    study_file, out = copy_run(finished, tmp_path)
    (out / "checkpoints" / "sub").mkdir()
    assert "sub is not a checkpoint" in refused(study_file, out, capsys)
    (out / "checkpoints" / "sub").rmdir()
    link = out / "checkpoints" / "unladen__X.ckpt"
    link.symlink_to(out / "checkpoints" / "unladen__SM-SA.ckpt")
    assert "unladen__X.ckpt is not a checkpoint" in refused(study_file, out, capsys)


def test_a_temporary_file_a_kill_left_is_not_opened(finished, tmp_path):
    study_file, out = copy_run(finished, tmp_path)
    # files.atomic_path's name for a checkpoint being written when the process was killed
    left = out / "checkpoints" / ".unladen__SM-SA.ckpt.k2j_9x.tmp"
    marker = tmp_path / "ran"
    left.write_bytes(pickle.dumps(_Marker(marker)))
    assert run(["optimise", str(study_file), "--out", str(out), "--resume"]) == 0
    assert not marker.exists()


def test_every_flipped_byte_is_refused(finished, tmp_path, capsys):
    study_file, out = finished
    original = (out / "checkpoints" / "unladen__SM-SA.ckpt").read_bytes()
    header_end = original.index(b"\n")
    path = tmp_path / "unladen__SM-SA.ckpt"
    path.write_bytes(original)
    checked(path, study_file)  # the file as written passes
    positions = [*range(header_end + 1), *np.linspace(header_end + 1, len(original) - 1, 60)]
    for position in map(int, positions):
        for flip in (0x01, 0x80, 0xFF):
            damaged = bytearray(original)
            damaged[position] ^= flip
            path.write_bytes(bytes(damaged))
            with pytest.raises(EvptError) as info:
                checked(path, study_file)
            message = str(info.value)
            assert message.startswith(f"checkpoint {path}: ") and "\n" not in message
            if position > header_end:
                assert "checksum mismatch (the file is damaged)" in message, position
    # and through the command line: exit status 2, no result written
    study_file, out = copy_run(finished, tmp_path)
    damaged = bytearray(original)
    damaged[len(original) // 2] ^= 0x01
    (out / "checkpoints" / "unladen__SM-SA.ckpt").write_bytes(bytes(damaged))
    assert "checksum mismatch" in refused(study_file, out, capsys)


def test_a_truncated_checkpoint_is_refused(finished, tmp_path, capsys):
    study_file, out = finished
    original = (out / "checkpoints" / "unladen__SM-SA.ckpt").read_bytes()
    header_end = original.index(b"\n")
    path = tmp_path / "unladen__SM-SA.ckpt"
    for length in (0, 1, header_end, header_end + 1, header_end + 100, len(original) - 1):
        path.write_bytes(original[:length])
        with pytest.raises(EvptError) as info:
            checked(path, study_file)
        expected = "no header line" if length <= header_end else "truncated"
        assert expected in str(info.value), length
    study_file, out = copy_run(finished, tmp_path)
    (out / "checkpoints" / "unladen__SM-SA.ckpt").write_bytes(original[: len(original) // 2])
    assert "(the file is truncated or damaged)" in refused(study_file, out, capsys)


def test_a_forged_checkpoint_with_a_pickled_array_is_not_unpickled(finished, tmp_path):
    study_file, out = finished
    original = (out / "checkpoints" / "unladen__SM-SA.ckpt").read_bytes()
    marker = tmp_path / "ran"
    arrays = arrays_of(original)
    arrays["pop_x"] = np.array([_Marker(marker)], dtype=object)
    path = tmp_path / "unladen__SM-SA.ckpt"
    path.write_bytes(forged(original, arrays, pickled=True))
    with pytest.raises(EvptError, match="pop_x.npy|cannot be read"):
        checked(path, study_file)
    assert not marker.exists()


def _one_design_more(arrays):
    for name in [k for k in arrays if k.startswith("pop_")]:
        arrays[name] = np.concatenate([arrays[name], arrays[name][:1]])


@pytest.mark.parametrize(
    ("change", "needle"),
    [
        (lambda a: a.update(pop_x=a["pop_x"][:, :1]), "pop_x has shape (10, 1), expected (10, 3)"),
        (lambda a: a.update(pop_g=a["pop_g"].astype(np.float32)), "pop_g is of dtype float32"),
        (_one_design_more, "a population of 11, expected 1 to 10"),
        (lambda a: a.pop("rng_state"), "its arrays are"),
        (lambda a: a.update(history_generation=a["history_generation"][::-1]), "its history"),
        (lambda a: a.update(nadir=np.zeros(0)), "ideal and nadir must be both"),
    ],
)
def test_a_forged_checkpoint_of_the_wrong_shapes_is_refused(finished, tmp_path, change, needle):
    study_file, out = finished
    original = (out / "checkpoints" / "unladen__SM-SA.ckpt").read_bytes()
    arrays = arrays_of(original)
    change(arrays)
    path = tmp_path / "unladen__SM-SA.ckpt"
    path.write_bytes(forged(original, arrays))
    with pytest.raises(EvptError) as info:
        checked(path, study_file)
    assert needle in str(info.value)
    path.write_bytes(forged(original, arrays_of(original)))  # the forgery itself passes
    checked(path, study_file)


def test_a_header_that_is_not_strictly_ours_is_refused(finished, tmp_path):
    study_file, out = finished
    original = (out / "checkpoints" / "unladen__SM-SA.ckpt").read_bytes()
    line, payload = original.split(b"\n", 1)
    header = json.loads(line)
    path = tmp_path / "unladen__SM-SA.ckpt"
    for changed, needle in (
        ({**header, "format": "evpowertrain.checkpoint/1"}, "format 'evpowertrain.checkpoint/1'"),
        ({**header, "extra": 1}, "its header has keys"),
        ({**header, "generation": 4.0}, "header generation = 4.0 is not a count"),
        ({**header, "generation": True}, "header generation = True is not a count"),
        ({**header, "payload_sha256": "0" * 63}, "not a SHA-256 digest"),
    ):
        line_of = json.dumps(changed, sort_keys=True, separators=(",", ":")).encode()
        path.write_bytes(line_of + b"\n" + payload)
        with pytest.raises(EvptError, match=needle.replace("(", r"\(")):
            checked(path, study_file)
    path.write_bytes(json.dumps(header, indent=1).replace("\n", "").encode() + b"\n" + payload)
    with pytest.raises(EvptError, match="not in canonical form"):
        checked(path, study_file)
    path.write_bytes(line[:-1] + b',"format":"x"}\n' + payload)
    with pytest.raises(EvptError, match="header is not JSON"):
        checked(path, study_file)


def test_only_checkpoint_names_are_read_or_written(problem, tmp_path):
    with pytest.raises(EvptError, match="not a checkpoint name"):
        optimise(problem, 8, 1, seed=1, checkpoint=tmp_path / "run.pkl")
    (tmp_path / "run.pkl").write_bytes(b"")
    with pytest.raises(EvptError, match="not a checkpoint file name"):
        optimise(problem, 8, 1, seed=1, checkpoint=tmp_path / "run.pkl", resume=True)


def test_a_checkpoint_of_a_run_with_no_feasible_design_resumes_the_same(study, tmp_path):
    """The closest infeasible design, unranked survivors and whole cells survive a resume."""
    from evpowertrain.optimisation.problem import Bound
    from evpowertrain.optimisation.run import problem_for

    # no [sweep]: its battery_kwh resolution does not apply to a battery of whole cells
    cells = study.with_changes(battery="cells", bounds={}, sweep={})
    problem = problem_for(cells, cells.cases[0], "IWM-SA", extra=[Bound("range", min=5000.0)])
    whole = optimise(problem, 10, 4, seed=1)
    path = tmp_path / "run.ckpt"

    class Killed(Exception):
        pass

    def stop(p):
        if p.generation == 2:
            raise Killed

    with pytest.raises(Killed):
        optimise(problem, 10, 4, seed=1, checkpoint=path, on_generation=stop)
    resumed = optimise(problem, 10, 4, seed=1, checkpoint=path, resume=True)
    assert len(whole.x) == 0 and whole.closest_x is not None
    np.testing.assert_array_equal(resumed.closest_x, whole.closest_x)
    np.testing.assert_array_equal(resumed.closest_g, whole.closest_g)
    assert resumed.history == whole.history


def test_the_fingerprint_follows_the_libraries_and_the_cycles_roles(study, monkeypatch):
    import pymoo

    case = study.cases[0]
    base = fingerprint(study, case, "IWM-SA")
    swapped = study.with_changes(energy_cycle=study.range_cycle, range_cycle=study.energy_cycle)
    assert fingerprint(swapped, case, "IWM-SA") != base
    followed = study.with_changes(follow_cycles=["udds"])
    assert fingerprint(followed, case, "IWM-SA") != base
    derived = study.with_changes(vehicle_changes={"in_wheel_machine": {"torque_factor": 2.6}})
    assert derived.base_vehicle.in_wheel_machine.map_file is None  # the map derived from it
    assert fingerprint(derived, case, "IWM-SA") != base
    monkeypatch.setattr(pymoo, "__version__", "0.0.0")
    assert fingerprint(study, case, "IWM-SA") != base


def test_a_run_resumed_on_a_local_cluster_resumes_from_the_checkpoints_checked(tmp_path):
    """With the cases on a local cluster of two workers, each worker resumes from the
    checkpoints the client read and checked (sent to it), not from the files read again: the
    fronts are the uninterrupted run's."""
    text = TINY + '[[cases]]\nname = "unladen"\n[[cases]]\nname = "laden"\npayload_kg = 300.0\n'
    study = load_study(tiny_study(tmp_path, study_text=text))
    whole_fronts, whole_history, _ = run_optimisations(study, tmp_path / "whole")

    class Killed(Exception):
        pass

    def stop(case, topo, progress):
        if (case, topo, progress.generation) == ("laden", "IWM-SA", 2):
            raise Killed

    with pytest.raises(Killed):
        run_optimisations(study, tmp_path / "cut", on_generation=stop)
    from evpowertrain.parallel import Place, open_executor

    with open_executor(Place(workers=2)) as executor:
        fronts, history, _ = run_optimisations(
            study, tmp_path / "cut", resume=True, executor=executor
        )
    pd.testing.assert_frame_equal(fronts, whole_fronts)
    pd.testing.assert_frame_equal(history, whole_history)
