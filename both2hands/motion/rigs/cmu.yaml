# The CMU motion capture database's BVH conversions (Hips, LHipJoint, LowerBack, Neck1,
# LeftFingerBase, LThumb ...). They carry no finger joints: bodies are read, and hands can be
# written to an .npz but not back into the BVH. Rig joint -> SMPL-H joint.
name: cmu
joints:
  Hips: pelvis
  LeftUpLeg: left_hip
  RightUpLeg: right_hip
  LowerBack: spine1
  LeftLeg: left_knee
  RightLeg: right_knee
  Spine: spine2
  LeftFoot: left_ankle
  RightFoot: right_ankle
  Spine1: spine3
  LeftToeBase: left_foot
  RightToeBase: right_foot
  Neck: neck
  LeftShoulder: left_collar
  RightShoulder: right_collar
  Head: head
  LeftArm: left_shoulder
  RightArm: right_shoulder
  LeftForeArm: left_elbow
  RightForeArm: right_elbow
  LeftHand: left_wrist
  RightHand: right_wrist
