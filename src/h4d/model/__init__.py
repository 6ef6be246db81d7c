"""The H4D networks: compositional encoder, Linear Motion Model, Motion-Comp, Shape-Comp."""
