"""Shared world knowledge every service may use: track geometry, steering geometry, the
station's screen layout. A leaf: it imports only `schemas` and the runtime's config loader."""
