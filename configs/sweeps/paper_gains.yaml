# The paper's scenario over PPC's convergence rate k1 and a plant whose masses are off by up to ±20 %:
# 4 x 5 = 20 runs of 30 s simulated (25-60 s on a 2-core machine with 2 workers, more when it is loaded).
#   .venv/bin/nsppc sweep configs/sweeps/paper_gains.yaml --out out/sweep_paper_gains
base: ../paper_planar_step.yaml
grid:
  controller.k1: [5, 10, 20, 40]
  simulation.plant.mass_scale: [0.8, 0.9, 1.0, 1.1, 1.2]
