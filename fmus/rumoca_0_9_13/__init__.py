"""Everything specific to rumoca 0.9.13: a compiler upgrade replaces this folder.

rumoca 0.9.13 is the only PyPI Modelica compiler that emits FMI; its output
needs these workarounds (each module's docstring has the details):

``compile``, ``worker``
    rumoca runs in a child process, since some constructs crash it; its
    diagnostics (positions in one combined source text, semantic errors without
    a position) are mapped back to file and line. rumoca writes every variable
    as a Real in modelDescription.xml; the Integer and Boolean declarations are
    read from its flattened model (the runtime checks that an Integer
    parameter is set to a whole number).
``binding_unfold``
    rumoca folds parameter-dependent bindings and start values (``k2 = 2*k``)
    to the literal of their default, so they would not follow ``k``; the
    folded ones are wrapped in ``noEvent(...)``, which it does not fold, and
    the sources compiled again.
``dependents``
    rumoca evaluates bindings and start expressions once, at instantiation;
    ``cosim_update_dependents()`` (derived from its ``initialize_defaults()``)
    evaluates them again from the parameters set before initialization.
``evaluation_order``
    rumoca's ``compute_algebraics`` is not always in dependency order; the
    passes that make every value the derivatives read fresh are counted.
``reduced_passes``
    most derivative evaluations need fewer statements than a full pass: the
    stage pass (what the derivatives read) and the input pass (what depends
    on the inputs, after only they changed) are derived from
    ``compute_algebraics``; results stay bit-identical.
``c_patches``
    text patches of the generated C (each raises BuildError if its pattern no
    longer matches) and the entry points the runtime renames and replaces.
``model_description``
    repairs rumoca's ``modelDescription.xml`` into one that passes fmpy's
    validator and states the FMU as built (Co-Simulation only, guid, starts,
    ``min``/``max`` as plain numbers, causalities, model structure, units).

The rest of ``fmus`` (sources, staging, zip, validation, the runtime C) is
the generic build.
"""

VERSION = "0.9.13"
"""The rumoca version these workarounds are written against (any other is refused)."""
