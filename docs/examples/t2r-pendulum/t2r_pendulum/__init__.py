"""Example text2reward plugin: Gymnasium's Pendulum."""
