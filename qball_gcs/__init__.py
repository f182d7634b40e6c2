"""qball-gcs: flatness-based trajectory planning and fault-tolerant re-planning over MAVLink."""

__version__ = "0.1.0"
