"""The panels of one live-view tab, one task each: the patient, its profile, the gait
controls, playback, the step table, the certification, learning and the cost landscape.

A panel builds its controls where the composer (``exogait.web.session``) opens its folder and
acts on them; what it needs of another panel (the episode the gait controls describe, the
patient shown) it is handed as a function by the composer, so panels never import or reach
into each other. What they all share is a ``tab.Tab``.
"""
