"""Adapters to other renderers' scenes and images (pyrender)."""
