"""Tasks: object-relative poses and teaching, bimanual grasp, coupled and decoupled manipulation, platform approach."""
