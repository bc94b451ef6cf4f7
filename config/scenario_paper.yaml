# The paper's case study (Section 5.1, Table 3): from rest at 0°, the servo is commanded a 30°, 1 Hz
# sine (ω_f = 2π rad/s, Eq. 19); at t_glide = 4.2 s the command becomes a hold at the 5° glide angle
# (Eq. 30). Servo: ζ_c = 0.5, ω_c = 6 rad/s (Eq. 17). Structural damping ζ_r = 0.07 for every mode.
# Load with efw_ros.core.scenario.load_scenario("config/scenario_paper.yaml").
servo: {zeta_c: 0.5, omega_c: 6.0}
initial_angle_deg: 0.0
modal_damping: 0.07
t_end: 10.0
commands:
  - {t: 0.0, sine: {amplitude_deg: 30.0, frequency_hz: 1.0}}
  - {t: 4.2, hold: {angle_deg: 5.0}}
