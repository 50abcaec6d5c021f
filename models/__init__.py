"""The science: DMP, goal model, cost, PI^2 and the HEHA simulation. Pure numpy and MuJoCo."""
