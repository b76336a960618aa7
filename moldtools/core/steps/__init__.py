"""The paper's procedure, one module per step, numbered in the order the design runs them
(`moldtools.core.pipeline.STEPS`): the centerline as a tree (3.3.1), the main plane (3.2.1),
the TBT part (2.2), the main body (3.2.2), the cutting mesh and parts A and B (3.3.1), theta
criticality and Eq. 1 (3.3.1), the selective cutting planes (3.3.1, Fig. 13), the mold parts
(3.3.1), the pull directions (the paper's A/B directions, and a cone for every sub-part), the
refinement cuts where a part still does not come off, and the self-checks."""
