# PPC against the task-space PID on the paper's scenario, under random funnel decay rates, null-space stiffness and
# plant mass errors: 8 draws x 2 controllers = 16 runs.
#   .venv/bin/nsppc sweep configs/sweeps/paper_random.yaml --out out/sweep_paper_random
base: ../paper_planar_step.yaml
random:
  funnel.decay: {uniform: [1.0, 4.0]}
  controller.null_frequency: {choice: [2.0, 4.0, 8.0]}
  simulation.plant.mass_scale: {uniform: [0.8, 1.2]}
samples: 8
seed: 1
controllers: [ppc, pid_task]
