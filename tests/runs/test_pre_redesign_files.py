"""A checkpoint and a ``model.zip`` written by the flat package (commit 2d05511, before issue
#33's rooms) load and go on with the code as it is now.

The files are ``tests/fixtures/pre_redesign/`` (made by ``tests/fixtures/make_pre_redesign.py``
with the old code: ContinuingSAC on ContinuingReacher-reset with layer norm, the α̃-toggle and
RND, 300 steps). Their pickles name the old modules (``sb3_continuing.policies``,
``sb3_continuing.buffers``...), which must still import.
"""

from __future__ import annotations

import importlib
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from sb3_continuing import ContinuingSAC
from sb3_continuing.runs.resume import load_checkpoint, resume

FIXTURE = Path(__file__).resolve().parents[1] / "fixtures" / "pre_redesign"
EXPECTED = json.loads((FIXTURE / "expected.json").read_text())


def test_the_old_model_zip_loads_and_acts_as_it_did() -> None:
    model = ContinuingSAC.load(FIXTURE / "model.zip", device="cpu")
    assert model.num_timesteps == EXPECTED["num_timesteps"]
    actions, _ = model.predict(
        np.asarray(EXPECTED["observations"], dtype=np.float32), deterministic=True
    )
    np.testing.assert_allclose(actions, EXPECTED["deterministic_actions"], atol=1e-5)
    assert model.alpha_toggle
    assert model.rnd is not None


def test_the_old_checkpoint_restores_the_run_and_goes_on(tmp_path: Path) -> None:
    folder = tmp_path / "checkpoints"
    shutil.copytree(FIXTURE / "checkpoints", folder)
    model = load_checkpoint(folder, device="cpu")
    assert model.num_timesteps == EXPECTED["num_timesteps"]
    assert float(model.r_bar) == EXPECTED["r_bar"]
    assert model.replay_buffer.size() == EXPECTED["buffer_size"]
    np.testing.assert_array_equal(model._last_obs, EXPECTED["last_obs"])  # the simulator's state
    resumed = resume(folder, total_timesteps=350, device="cpu")
    assert resumed.num_timesteps == 350
    assert resumed.replay_buffer.size() == 350
    assert (folder / "step_000000000350" / "manifest.json").is_file()


@pytest.mark.parametrize("name", [EXPECTED["policy_class"], EXPECTED["buffer_class"]])
def test_the_class_paths_in_the_old_pickles_still_import(name: str) -> None:
    module, _, attribute = name.rpartition(".")
    assert getattr(importlib.import_module(module), attribute).__name__ == attribute
