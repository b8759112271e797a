"""The robot model: spatial algebra, bodies, the serial chain and its readers (URDF, MJCF), the shipped robots."""
