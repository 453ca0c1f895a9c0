"""Markers to segment angles: marker conventions, pelvis, hip and joint centres, sagittal angles, normalisation."""
