"""Dataset replay of ETH/UCY recordings (filled in below the social-force facade)."""
