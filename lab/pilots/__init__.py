"""Synthetic pilots: the decision model, its neuromuscular and perception parts, the
participants, the scene they see, the pilot kinds and the `PilotSource` that flies them."""
