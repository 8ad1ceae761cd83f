"""A real Franka arm through Franka's ``pylibfranka``: the 1 kHz tick with the impedance
laws and reflexes, kinesthetic teaching, and the real cells. A ``Backend``, peer of ``sim``;
it never imports MuJoCo."""
