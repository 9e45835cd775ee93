"""The energy-model validator: the paper's Fig. 4 from the models and from renders.

One strip camera looks down at a laterally infinite puddle (see
:mod:`polarwater_simulator.water_slab`); every image row sees the water at a different
reflection angle, so one render per light source gives the whole curve. The
camera is level (no roll) and its image rows lie in the vertical reflection
plane, so ``E_perp = (S0 + S1) / 2`` and ``E_par = (S0 - S1) / 2``. Rows above
the horizon see the source itself and normalize the render to the source's
radiance (total 1, as in the model).

Parameters with a definition. The paper's ``mu_particles`` and ``mu_bottom``
are fractions of the entering energy F^S that particles and the bottom send
back. The validator measures them with an irradiance meter just below the
surface (:meth:`WaterSlab.irradiance_meter`): ``mu_p + mu_b`` is the upwelling
flux there over the flux that entered, and ``mu_particles`` the same with the
bottom black; ``mu_bottom`` is the rest, what the bottom adds in this puddle.
``parameters="single_pass"`` instead takes ``mu`` as given and builds the
slab from them (the first generation's mapping, for its old figures).

Models (:data:`MODELS`): ``model`` is the paper's eqs ``reflr_energy_*`` with
these ``mu``; ``refined`` is the adding-doubling slab
(:mod:`polarwater_simulator.radiative_transfer`), which takes the puddle's
physical properties; ``refined_v1`` is the first generation's refinement
(:func:`polarwater_simulator.physics.reflected_energy_refined`), fed the single-pass
``mu`` of the measured ones (:func:`polarwater_simulator.physics.single_pass_mu`; before
2026-12-23 it took the measured ``mu`` and counted the internal reflections twice, 1.05-2.04x
the adding-doubling code). It assumes isotropic upwelling radiance: exact for clear water over
a Lambertian bottom, up to 1.8x the adding-doubling radiance at normal exit for a thin,
bright particle layer over a black bottom, whose upwelling radiance brightens towards grazing.

Cases: ``unpolarized``, ``perp80``, ``par80`` (the paper's three sources);
``specular`` (clear water over a black bottom) is rendered three ways: the
full dielectric (noisy: it picks reflection or refraction at random), its
reflected lobe alone (noise free, checked at 0.5 %) and its transmitted lobe
alone (must return nothing). ``specular_mirror`` is Mitsuba's smooth
``conductor`` at eta = n, k = 0, an independent noise-free Fresnel mirror.

``run_sweep`` repeats the three sources over :data:`SWEEP` puddles and
records the models' errors per angle.

The validator is split by concern:

* :mod:`~polarwater_experiments.validation.cases`: angles, tolerances, sources, puddles, the configuration;
* :mod:`~polarwater_experiments.validation.scenes`: the Mitsuba scene dicts and renders;
* :mod:`~polarwater_experiments.validation.quadrature`: numpy angle bins and the sources' entering flux;
* :mod:`~polarwater_experiments.validation.models`: the energy models compared (:data:`MODELS`);
* :mod:`~polarwater_experiments.validation.measure`: ``mu`` from the meters, one case per source;
* :mod:`~polarwater_experiments.validation.claims`: checks, claims and worst errors;
* :mod:`~polarwater_experiments.validation.presentation`: the findings' prose;
* :mod:`~polarwater_experiments.validation.runs`: :func:`run_validation` and :func:`run_sweep`.

``polarwater validate`` and ``polarwater experiment validate`` run it; import its names from the
module that holds them.
"""
