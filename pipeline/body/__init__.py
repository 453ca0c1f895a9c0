"""The subject's body: height and mass, anthropometry (thesis Appendix A.1)."""
