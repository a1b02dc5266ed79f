# The slidercrank graph with the example rig driver in the plant's place (slidercrank-run main
# --graph this-file). The device (slidercrank-rig-device) is the hardware: it is not part of the
# graph and must be running, in the same clock_mode, before the graph starts (docs/rig-example.md).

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

  plant:
    executable: slidercrank-rig-driver
    name: plant
    params_files: ["pkg://slidercrank_rig_example/config/rig.yaml"]
    parameters:
      # On a shared 2-core machine a Python process is sometimes not run for 0.1-0.4 s: the
      # watchdog and the device I/O allow that here, as the emulator's graph does. A rig keeps
      # rig.yaml's 0.1 s.
      command_timeout: 0.5
      io_timeout: 0.5
