"""Normal-gait reference sets (Winter, Schwartz 2008, Pinzone 2014) and the shipped data."""
