# The replaced recipe (default_wiener_s03.yaml) with the blender trained on branch outputs sampled
# as the model samples them, without guidance (stage2.guidance: 1): the default's blender learns its
# correction on guided text-branch hands, then corrects unguided ones. Only stage 2 differs, so it
# can start from a finished run of that recipe (`--init-from`).
base: default_wiener_s03.yaml
stage2:
  guidance: 1.0
output_dir: runs/default_unguided_blender
