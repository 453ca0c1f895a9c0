"""Trial files in and out: the format-blind `Trial`, format sniffing, C3D and Vicon Nexus CSV."""
