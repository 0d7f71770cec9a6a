"""Network and demand generators for marl_tsc.

Pure Python plus SUMO's ``netconvert`` binary; nothing here imports ``marl_tsc``.

Pipeline: a networkx graph of junctions (:mod:`generators.layouts`) -> SUMO plain XML
(:mod:`generators.plain_xml`) -> ``netconvert`` -> ``.net.xml`` (:mod:`generators.netconvert`);
demand -> ``.rou.xml`` (:mod:`generators.demand`). :mod:`generators.paper` writes the paper's
intersection and its traffic patterns P1-P4 into ``networks/single/``.
"""
