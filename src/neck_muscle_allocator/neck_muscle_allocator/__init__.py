"""
Static neck model and 258-muscle load sharing (de Bruijn et al. 2016, sections 5-6).

Pure Python (numpy, proxsuite) except the *_node modules.
"""
