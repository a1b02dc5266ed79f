# graph.yaml with the controller on law 'seek' (issue 27, docs/controller.md):
#   slidercrank-run main --graph ros_ws/src/slidercrank_bringup/config/graph_seek.yaml
# The slidercrank graph as the runner (slidercrank-run, the project's stand-in for ros2 launch)
# starts it: one entry per node, each a separate OS process.
#
#   executable    console script (on the venv's PATH) or absolute path
#   name          node name (remapped with __node)            namespace  node namespace (__ns)
#   params_files  --params-file arguments; "pkg://<package>/<path>" is a file of a package
#   parameters    -p overrides (nested: sub-tables, model.k)   remaps     -r from:=to
#   args          plain arguments before --ros-args
#
# Swapping the rig's driver in for the emulator is one setting: nodes.plant.executable (plus its
# own params_files). The controller and the recorder stay as they are. See docs/rig-driver.md.

namespace: /slidercrank

nodes:
  recorder:
    executable: slidercrank-record
    name: recorder
    args: ["--all", "--include-hidden-topics"]

  controller:
    executable: slidercrank-controller
    name: controller
    params_files: ["pkg://slidercrank_controller/config/controller.yaml"]
    parameters:
      law: seek
      exact_switch_off: true

  plant:
    executable: slidercrank-plant
    name: plant
    params_files: ["pkg://slidercrank_plant/config/plant.yaml"]
    parameters:
      # On a shared 2-core machine a Python process is sometimes not run for 0.1-0.4 s; the
      # emulator's watchdog allows that here (the plant's own stalls are excused anyway). A rig
      # driver keeps its own timeout (plant.yaml / the contract: 0.1 s).
      command_timeout: 0.5
