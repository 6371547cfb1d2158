# The default recipe with the blender trained on branch outputs sampled as the model samples
# them, without guidance (stage2.guidance: 1): the default's blender learns its correction on
# guided text-branch hands, then corrects unguided ones. Only stage 2 differs, so it can start
# from a finished default run (`--init-from`).
base: ../default.yaml
stage2:
  guidance: 1.0
output_dir: runs/default_unguided_blender
