"""The render budget, chosen by measurement: error, stereo and detector quality, and time against spp.

One fixed on-road drive (puddles near and far) is rendered once per frame
and view as a chain of independent renders of 1, 1, 2, 4, ... spp, whose
running means are the 1, 2, 4, ..., 64 spp images (an average of
independent estimates is an estimate at the summed sample count). Each
budget is then recorded twice, raw and denoised by OIDN with its albedo and
normal guides (denoising is post-processing, so nothing is rendered twice),
and written as its own dataset. Against a reference rendered at
``reference_spp`` on a band of rows (the road from about 5 to 25 m ahead):

* per-pixel RMS error of the images behind the horizontal and the vertical
  polarizer (relative to the reference's mean), and of the polarizers'
  contrast ``(H - V) / (H + V)``, on water and on road pixels;
* RMS error of DoLP and AoLP from the raw Stokes images;
* the mean water contrast with and without denoising (does OIDN wash out the
  H/V difference?);
* SGBM's disparity error against the ground truth on road pixels;
* the detector's metrics (train and test split of the drive), against the
  reference's: each the mean over ``detector_seeds`` trainings that differ in
  their pixel samples and mixture starts, with its standard error (one
  training's precision scatters by 0.02-0.03 on these 6 test frames, more than
  the tolerance);
* seconds per stereo pair (render time fitted as ``a + b spp`` per view over
  every render of the chain, plus the measured guides, denoiser, sensor
  model, ground-truth and write times).

The detector's reference is the chain's largest budget (256 spp over the
whole frame in the full plan), raw or denoised, whichever is closer to the
band reference; ``budget.json`` says which.

The default budget is the cheapest whose detector metrics are all within
``DETECTOR_TOLERANCE`` of the reference's and whose water contrast error is
at most ``WATER_DOLP_TOLERANCE``. ``max_depth`` is measured on the reference
band of the first frame's left view: energy reaching the camera at 3, 4, 6
and 8 bounces against 16, and the render time.

Every stage writes its results as it goes, so an interrupted run resumes and
a partial run can be reported.

The experiment is split by concern:

* :mod:`~polarwater_experiments.render_budget.plan`: plans, tolerances and the drive's scene;
* :mod:`~polarwater_experiments.render_budget.chain`: the render chain and the max_depth study;
* :mod:`~polarwater_experiments.render_budget.metrics`: image, Stokes and disparity errors;
* :mod:`~polarwater_experiments.render_budget.noise`: the reference's own noise;
* :mod:`~polarwater_experiments.render_budget.choice`: the choice rule and ``budget.json``;
* :mod:`~polarwater_experiments.render_budget.scoring`: the detector over seeds;
* :mod:`~polarwater_experiments.render_budget.progress`: resume bookkeeping;
* :mod:`~polarwater_experiments.render_budget.run`: :func:`run_budget`;
* :mod:`~polarwater_experiments.render_budget.presentation`: tables, summary and figure.

``polarwater experiment budget`` runs it (the registry, :mod:`polarwater_experiments.studies`);
import its names from the module that holds them.
"""
