"""What leaves gaitlab besides JSON: CSV, C3D, OpenSim .trc/.mot, figures, the PDF summary."""
