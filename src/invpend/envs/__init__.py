"""The task on top of the rig (reward, termination, starts), the Gymnasium, vector and gymnax environments, the
guard and rendering."""
