# The paper's modal tables for the Reinforced Rectangular Structure (25 x 15 elements, FEM):
#   frequencies_hz: Table 1 "Natural frequencies of first 10 structural modes" [Hz]
#   gim_kg_m:       Table 2 "Generalised inertial moment of first 10 structural modes" [kg m],
#                   Gamma_r of Eq. 16 with the paper's (unstated) mode-shape signs.
# Mode 6 (57.50 Hz, Gamma = 0) is an in-plane mode; a plate-bending model has no such mode.
# No mode shapes: load with efw_ros.core.model_sources.load_modal_model("config/paper_modes.yaml").
frequencies_hz: [2.56, 6.81, 16.57, 27.11, 44.33, 57.50, 59.24, 68.65, 71.97, 102.52]
gim_kg_m: [0.1837, -0.0334, -0.0178, 0.0092, 0.0064, 0.0000, 0.0007, 0.0027, -0.0011, -0.0032]
damping: 0.07       # modal damping ratio zeta_r, every mode (the paper's case study)
