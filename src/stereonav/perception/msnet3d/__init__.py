"""MobileStereoNet-3D: group-wise correlation volume, 3-D hourglasses, soft-argmin disparity."""
