kwsim_add_test(test_display_surface_store SOURCES surface_store_test.cc LIBS kwsim_display_surfaces TIMEOUT 300)
# ---- kwsim-display tests (below) ----
