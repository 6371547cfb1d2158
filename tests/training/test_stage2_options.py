"""Stage-2 options: the "w/o hand projection" ablation and guided stage-2 samples."""

from dataclasses import replace

import numpy as np
import pytest
import torch
from test_stage2_sampled import CLIPS, _config

from both2hands import Both2HandsPipeline
from both2hands.motion.demo import demo_motion
from both2hands.projection import project_normalized
from both2hands.training.loop import _prepare_run
from both2hands.training.stage2_inputs import sample_branch_outputs


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    run = _prepare_run(_config(tmp_path_factory.mktemp("run")), CLIPS, False)
    torch.nn.init.normal_(run.text_denoiser.null_text)  # so that guidance matters
    run.body_denoiser.eval()
    run.text_denoiser.eval()
    return run


def _sample(run, **options):
    with torch.inference_mode():
        return sample_branch_outputs(
            run.bank,
            run.text_table,
            (run.body_denoiser, run.text_denoiser),
            run.diffusion,
            run.skeleton,
            count=3,
            sampler="ddim",
            num_steps=3,
            seed=0,
            **options,
        )


def test_without_projection_the_stage2_text_input_is_the_local_hands(run):
    projected, local = _sample(run), _sample(run, hand_projection=False)
    torch.testing.assert_close(local.windows, projected.windows)
    bodies = run.bank.batch(local.windows, generator=torch.Generator().manual_seed(0)).body
    again = project_normalized(local.hands_text.float(), bodies, run.bank.stats, run.skeleton)
    torch.testing.assert_close(again, projected.hands_text.float(), atol=3e-2, rtol=0)
    assert (local.hands_text.float() - projected.hands_text.float()).abs().mean() > 0.1


def test_stage2_guidance_changes_the_text_branch_only(run):
    plain, guided = _sample(run), _sample(run, guidance=3.0)
    torch.testing.assert_close(guided.hands_body, plain.hands_body, atol=0, rtol=0)
    assert (guided.hands_text.float() - plain.hands_text.float()).abs().mean() > 1e-3


def test_training_without_projection_exports_the_ablation(tmp_path):
    from both2hands.training import train

    config = _config(tmp_path / "run")
    config = replace(
        config,
        model=replace(config.model, hand_projection=False),
        stage2=replace(config.stage2, guidance=2.0),
        blend_loss=replace(config.blend_loss, mode="ground_truth"),
    )
    model_dir = train(config, motions=CLIPS, show_progress=False)
    pipe = Both2HandsPipeline.from_pretrained(model_dir)
    assert pipe.model.config.hand_projection is False
    result = pipe(text="make a fist", body=demo_motion(30), sampler="ddim", num_steps=2, seed=0)
    assert np.isfinite(result.hand_pose).all()
    with pytest.raises(ValueError, match=r"stage2\.guidance"):
        replace(config.stage2, guidance=0.0)
    with pytest.raises(ValueError, match="sampled only"):
        replace(config.stage2, inputs="single_step")
    with pytest.raises(ValueError, match="hand_projection"):
        replace(config, blend_loss=replace(config.blend_loss, mode="paper"))


def test_residual_blender_trains_exports_and_reloads(tmp_path):
    from both2hands.training import train

    config = _config(tmp_path / "run")
    blender = replace(config.model.blender, residual="text")
    config = replace(config, model=replace(config.model, blender=blender))
    model_dir = train(config, motions=CLIPS, show_progress=False)
    pipe = Both2HandsPipeline.from_pretrained(model_dir)
    assert pipe.model.config.blender.residual == "text"
    # Trained, the output layer is no longer zero: the blender corrects X_T.
    assert pipe.model.networks["blender"].output.weight.abs().max() > 0
    result = pipe(text="make a fist", body=demo_motion(30), sampler="ddim", num_steps=2, seed=0)
    assert np.isfinite(result.hand_pose).all()


@pytest.mark.parametrize("hand_projection", [True, False])
def test_pipeline_blends_what_the_model_was_trained_on(
    tiny_model_folder, monkeypatch, hand_projection
):
    import both2hands.generation as pipeline_module  # the generation core the pipeline runs

    pipe = Both2HandsPipeline.from_pretrained(tiny_model_folder)
    pipe.model = replace(
        pipe.model, config=replace(pipe.model.config, hand_projection=hand_projection)
    )
    seen = {}

    def projecting(hands_local, *args):
        seen["local"] = hands_local
        seen["projected"] = project_normalized(hands_local, *args)
        return seen["projected"]

    def blending(blender, hands_body, hands_text, **kwargs):
        seen["blended_text"] = hands_text
        return hands_body

    monkeypatch.setattr(pipeline_module, "project_normalized", projecting)
    monkeypatch.setattr(pipeline_module, "blend", blending)
    pipe(text="make a fist", body=demo_motion(30), sampler="ddim", num_steps=2, seed=0)
    assert seen["blended_text"] is seen["projected" if hand_projection else "local"]
