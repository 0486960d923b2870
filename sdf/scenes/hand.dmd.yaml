# The hand alone, palm welded to the world frame (palm top face at z = 0).
directives:
- add_model:
    name: cybhand
    file: package://cybhand_drake/cybhand.sdf
- add_weld:
    parent: world
    child: cybhand::palm
