"""The paper's studies, kept beside the core they check: its printed solution with the errata
(paper_solution, Eq. 21–54, Table 4, the glide restart), the steady-amplitude sensitivity
(sensitivity, Eq. 43, Fig. 2–3), the mode-count convergence (convergence, Fig. 10–11) and the
closed form against a full-order FE transient (verification, Fig. 8). Each draws its own figure.
It may import efw_ros.core and the figure helpers in efw_ros.plotting; not the nodes, the
analysis or the CLI, and nothing of ROS or rosbags.
"""
