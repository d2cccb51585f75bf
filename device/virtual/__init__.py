"""Virtual subjects: behaviour models that drive the servo loop's hand input (HandInput, device/loop_state.py).

params.py       per-subject parameters, the population presets (novice default, expert, easy) they are drawn from (seeded)
motion.py       OU wander, tremor, minimum jerk, the correcting hand (per-sample part)
path_subject.py path-following subject;  target_subject.py target-reaching subject
target_mechanisms.py  its human mechanisms;  min_jerk_plan.py  its queue of minimum-jerk movements
cohort.py       simulate_trial / simulate_cohort through the real SimulatedOmni + constraint + recorder
"""
