"""The paper's I-PD (Figure 4): its parameters and reference controller (law), its C values
and the C templates (templates/ctrl.h, ctrl.c), which the improved law shares."""
