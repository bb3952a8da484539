// GNG sample loop in fabric, fixed node count (a step of issue 10; no insertion, no AXI4-Lite yet):
// samples arrive on an AXI4-Stream and each runs, with no host access in between:
//   1. gng_kernel's fused sweep with search (the marks of the previous sample applied first, the errors
//      decayed if the previous sample was an update);
//   2. gng_loop_seq on the search result (res_ready): the adjacency's UPDATE(winner, second) and the
//      marks of the next sweep (the winner's surviving neighbours move, the nodes left without edges are
//      killed), while the kernel's square root runs in the background (the winner's error add is a
//      pending item of a later sweep).
// Early start: after an update that is neither an insertion point nor the epoch's last sample (decided
// from the result word, as the sequencer decides `updated`), the next sample's sweep starts with the
// result strobe (the sample accepted ahead while the sweep ran; the kernel takes the start in its done
// state), and while H < 2 after any result that is neither a possible lambda-th update nor the last,
// update or not, with the result's release itself (the kernel's auto start, a cycle before the strobe);
// it runs beside the whole update;
// that update's marks go to the kernel as late ones (mark_late: the moves to its fix-up unit, the kills
// to its late list) and the sweep's result is held (k_hold) until the update is finished, in working
// cycles (see `cycles`): then a stale late move in the lanes' pair, or a late kill as winner or second,
// replays the search (gng_kernel). The list takes the late kills and the next sample's marks,
// 2 (DEG + 1) at most, checked against LIST_MAX.
// After the epoch's last sample (TLAST) a flush sweep (no search) applies the last marks and decay, then
// the node and edge tables go out on the output stream, TLAST on the last word, and irq rises (until
// irq_ack).
// Insertion (NeuPy's, in the driver's fixed point): after every lam-th update (lam > 0), if fewer than
// max_nodes nodes live (slots in use less the free ones): a sweep without search or decay (the pending
// moves and kills applied, the largest-error node `top` found), top's adjacency row read, each
// neighbour's error read (the largest wins, ties to the lower slot), top read; the errors of top and
// its mate times `split` (Q1.16, floored), the new node at the floored midpoint with error 0, in the
// lowest free slot (a killed node's, from a bitmap scanned FREE_WORD bits a step) or else slot n_cur,
// which then grows by one; the edge split (gng_adjacency SPLIT). No neighbour: no insertion. The
// update's decay stays pending for the next sweep (NeuPy decays after the insertion).
// Sample word (hw/gng_spec.toml [fields], LOOP_*): x [11:0], y [23:12] (integer pixels).
// Output frame: per slot < n_active three words: {valid [31], x [19:0]}, y [19:0], error [31:0]; then one
// EDGE word per edge (LOOP_TAG_*, LOOP_EDGE_*: tag 2 [31:30], b [9:0], a [19:10], age [27:20], a < b, rows in
// slot order); then LOOP_STAT_WORDS words: the epoch's updates (samples not skipped), the low and high
// words of its winners' distance sum (the kernel's dsum, Q40.8: its difference since the epoch's first
// sample; the kernel clears dsum only at CLEAR and reset), the kernel's error gain H (Q2.30: each node's
// error word is e' = E * H); then END (tag 3, edge count [LOOP_END_COUNT_BITS-1:0], TLAST).
// Host port (while idle, the stream waits): host_start runs one kernel command (host_cmd, host_arg*:
// CLEAR, WRITE of a node, ...) and takes n_active as the slots in use (a graph load: the free slots and
// the insertion phase are forgotten); host_clear_edges empties the adjacency.
// `cycles` counts the working cycles (not those waiting for a sample, not those with an output word held
// by TREADY low): a sample costs the kernel's sweep up to its result + the sequencer's command +
// LOOP_SAMPLE_OVERHEAD, or after an early start up to the next sweep's start (LOOP_EARLY_START,
// LOOP_AUTO_START) and the
// next result waits for the update's end; a sample accepted ahead costs no cycle, one waited for in
// S_EARLY neither (nor the strobe's cycle then, nor an auto start's own cycle: the working cycles after
// the start are the same as with the sample there). That end is
// taken in working cycles (the sequencer's cycle count against the working cycles since its start), and
// so is the kernel's root unit (its `tick`), so neither the kill list, the hold nor the root's wait
// depends on the stream's pauses. The write-back is pipelined (a slot's kernel READ, a row's adjacency
// READ, while the words before go out: S_NOUT, S_EDGES) and every step of it falls on a working cycle
// (a word held stops it), so its count does not depend on TREADY either.
// Reset clears the registers, not the node and edge memories (block RAM): clear both first.
`timescale 1ns / 1ps
`default_nettype none
`include "gng_spec.vh"

module gng_loop_core #(
    parameter LANES = 16,           // distance lanes: a power of two, 1..64 (checked by gng_kernel)
    parameter N_MAX = `GNG_N_MAX,   // node slots: a power of two, max(4, LANES)..2**MARK_ENTRY_BITS
    parameter DEG = `GNG_DEG_MAX    // adjacency entries per row: 2..LIST_MAX - 1 (checked by gng_loop_seq)
) (
    input  wire                          clk,
    input  wire                          rst,
    // parameters, held for the epoch
    input  wire [`GNG_N_ACTIVE_BITS-1:0] n_active,   // slots swept and written back: 2..N_MAX
    input  wire [`GNG_RATE_BITS-1:0]     rate_win,
    input  wire [`GNG_RATE_BITS-1:0]     rate_neigh,
    input  wire [`GNG_GAIN_BITS-1:0]     inv_decay,  // 1 / error decay, Q2.30 in [1, 2) (the kernel's gain step)
    input  wire [`GNG_DIST2_BITS-1:0]    min_dist2,
    input  wire [`GNG_AGE_BITS-1:0]      max_age,
    input  wire [`GNG_N_ACTIVE_BITS-1:0] lam,        // insert every lam updates; 0: never
    input  wire [`GNG_N_ACTIVE_BITS-1:0] max_nodes,  // no insertion with this many nodes live (<= N_MAX)
    input  wire [`GNG_RATE_BITS-1:0]     split,      // the split error decay, Q1.16
    // host commands while idle
    input  wire                          host_start,
    input  wire [31:0]                   host_cmd,
    input  wire [31:0]                   host_arg0,
    input  wire [31:0]                   host_arg1,
    input  wire [31:0]                   host_arg2,
    input  wire [31:0]                   host_arg3,
    input  wire                          host_clear_edges,
    input  wire                          irq_ack,
    output wire                          busy,
    output reg                           irq,
    output reg  [31:0]                   cycles,
    output wire                          trace_valid,  // a search result taken by the sequencer
    output wire [31:0]                   trace_result, //   (the kernel's RES_WIN word)
    output wire                          trace_ins,    // a node inserted, in slot trace_ins_slot
    output wire [$clog2(N_MAX)-1:0]      trace_ins_slot,
    output reg  [`GNG_N_ACTIVE_BITS-1:0] n_nodes,      // the slots in use
    // AXI4-Stream in: samples, TLAST on the epoch's last
    /* verilator lint_off UNUSEDSIGNAL */  // bits [31:24] of a sample word are zero
    input  wire [31:0]                   s_axis_tdata,
    /* verilator lint_on UNUSEDSIGNAL */
    input  wire                          s_axis_tvalid,
    input  wire                          s_axis_tlast,
    output wire                          s_axis_tready,
    // AXI4-Stream out: the node and edge tables, END with TLAST
    output reg  [31:0]                   m_axis_tdata,
    output reg                           m_axis_tvalid,
    output reg                           m_axis_tlast,
    input  wire                          m_axis_tready
);
    localparam IW = $clog2(N_MAX);
    localparam NB = `GNG_N_ACTIVE_BITS;  // slot counts (n_active, max_nodes, the slots in use)
    localparam EB = `GNG_LOOP_END_COUNT_BITS;  // the edge count END carries
    localparam AW = `GNG_AGE_BITS;
    localparam CB = `GNG_COORD_INT_BITS + `GNG_COORD_FRAC_BITS;
    localparam SB = `GNG_SAMPLE_BITS;

    generate
        if (N_MAX < 4 || N_MAX < LANES || N_MAX > (1 << `GNG_MARK_ENTRY_BITS) || (N_MAX & (N_MAX - 1)) != 0) begin : g_bad_n_max
            GNG_LOOP_N_MAX_must_be_a_power_of_two_from_max_4_LANES_to_2_pow_MARK_ENTRY_BITS bad_parameter();
        end
        if (`GNG_LOOP_EARLY_START != 0 || `GNG_LOOP_AUTO_START != -1) begin : g_bad_early_start
            GNG_LOOP_EARLY_START_must_be_0_and_AUTO_START_minus_1_the_strobe_and_the_release bad_parameter();
        end
        if (2 * (DEG + 1) > `GNG_LIST_MAX) begin : g_bad_list
            GNG_LOOP_LIST_MAX_must_hold_two_samples_marks_2_DEG_plus_2 bad_parameter();
        end
        if (N_MAX * DEG / 2 >= (1 << `GNG_LOOP_END_COUNT_BITS)) begin : g_bad_end_count
            GNG_LOOP_END_COUNT_BITS_must_count_N_MAX_times_DEG_over_2_edges bad_parameter();
        end
        if (`GNG_LOOP_NODE_VALID_BIT < CB || `GNG_LOOP_NODE_VALID_BIT > 31) begin : g_bad_valid_bit
            GNG_LOOP_NODE_VALID_BIT_must_sit_above_x_in_the_32_bit_word bad_parameter();
        end
        if (`GNG_NODE_OP_CYCLES - 1 > `GNG_LOOP_NODE_WORDS || `GNG_ADJ_READ_CYCLES > 7) begin : g_bad_wb_pipe
            GNG_LOOP_a_READ_result_must_come_within_a_slot_words_and_ADJ_READ_CYCLES_below_8 bad_parameter();
        end
        if (`GNG_LOOP_STAT_WORDS != 4 || `GNG_DSUM_BITS <= 32 || `GNG_DSUM_BITS > 64 || `GNG_GAIN_BITS != 32) begin : g_bad_stats
            GNG_LOOP_STAT_WORDS_must_be_4_updates_a_DSUM_of_33_to_64_bits_in_two_words_and_the_gain bad_parameter();
        end
    endgenerate

    localparam [4:0] S_IDLE = 5'd0, S_KSTART = 5'd1, S_KWAIT = 5'd2, S_SSTART = 5'd3, S_SWAIT = 5'd4,
                     S_NOUT = 5'd5, S_EDGES = 5'd6, S_ENDOUT = 5'd9,
                     S_ICHK = 5'd10, S_ICHK2 = 5'd11, S_INB = 5'd12, S_INB2 = 5'd13, S_ISCAN = 5'd14,
                     S_ISCAN2 = 5'd15, S_IENC = 5'd16, S_IMUL1 = 5'd17, S_IMUL2 = 5'd18, S_IFIN = 5'd19,
                     S_IEND = 5'd20, S_EARLY = 5'd21;
    localparam [3:0] P_SAMPLE = 4'd0, P_FLUSH = 4'd1, P_HOST = 4'd2, P_NODE = 4'd3, P_ROW = 4'd4,
                     P_CLEAR = 4'd5, P_IFLUSH = 4'd6, P_IROW = 4'd7, P_INB = 4'd8, P_ITOP = 4'd9,
                     P_IWT = 4'd10, P_IWM = 4'd11, P_IWN = 4'd12, P_ISPLIT = 4'd13;
    localparam EW = `GNG_ERR_BITS;
    localparam ROW_READ = `GNG_ADJ_READ_CYCLES;
    localparam RB = `GNG_RATE_BITS;
    localparam FW = (N_MAX < `GNG_LOOP_FREE_WORD) ? N_MAX : `GNG_LOOP_FREE_WORD;  // free bits a scan step
    localparam FWB = $clog2(FW);
    localparam NW = N_MAX / FW;
    localparam NWB = (NW > 1) ? $clog2(NW) : 1;

    reg [4:0]    state;
    reg [3:0]    phase;
    reg [31:0]   cmd_r, arg0_r, arg1_r, arg2_r, arg3_r;
    reg          last_r, pend;
    // the sample's update: booked (its first sequencer cycle), an insertion due after it, an early start
    reg          booked, ins_due, early;
    reg          k_hold, s_seen;   // the kernel's result held; the sequencer's done seen
    reg          late_a;           // an elig_a start waited for its sample: its start cycle not counted
    reg          nx_v, nx_last;    // the next sample, taken ahead while a sweep runs
    reg [`GNG_LOOP_Y_LSB+SB-1:0] nx_d;
    reg [15:0]   vc;               // working cycles since the sequencer's start
    reg [IW-1:0] slot;
    reg [1:0]    wsel;
    reg [EB-1:0] edges;
    reg [DEG-1:0] emask;
    // the pipelined write-back: a slot's y and error (its first word goes out at once) and a row's
    // entries, captured as the next slot's kernel READ or the next row's adjacency READ starts; the row
    // read (rrow) and the row going out (erow), `slot` the next row to read; the last slot loaded, the
    // last row read (or taken); working cycles since the last row READ started (rc, saturating)
    reg [CB-1:0] cap_y;
    reg [`GNG_ERR_BITS-1:0] cap_e;
    reg [DEG*IW-1:0] c_nb;
    reg [DEG*`GNG_AGE_BITS-1:0] c_age;
    reg [IW-1:0] rrow, erow;
    reg          slot_last, ldone, r_last, rdone;
    reg [2:0]    rc;

    // ---------------------------------------------------------------- insertion state
    reg [NB-1:0] n_cur;                  // slots in use: swept, written back
    reg [`GNG_N_ACTIVE_BITS-1:0] lam_cnt, lam_m1;  // updates since the last insertion point; lam - 1
    reg          lam_hit, lam_en;        // registered: lam_cnt >= lam - 1, lam != 0
    reg [N_MAX-1:0] freem;               // killed slots, free for reuse
    reg [NB-1:0] free_cnt, live_r;
    reg [IW-1:0] mate, new_slot, cur_nb, scan_base;
    reg          best_v, c_gt, c_eq, c_lt, from_free;
    reg [EW-1:0] best_err, top_err;
    reg [CB-1:0] best_x, best_y, top_x, top_y;
    /* verilator lint_off UNUSEDSIGNAL */  // the sums' low bits and the products' fraction are floored away
    reg [CB:0]   sx, sy;
    (* keep *) reg [EW+RB-1:0] p_t, p_m;  // the split-error products (one DSP pair each)
    /* verilator lint_on UNUSEDSIGNAL */
    reg [NWB-1:0] ptr, ptr_last;
    reg [FW-1:0] fw_r, fw_oh;
    assign trace_ins = (state == S_IFIN);
    assign trace_ins_slot = new_slot;

    // n_cur - 1, registered (n_cur changes only at a host command or an insertion, many cycles before the
    // write-back and the next scan read it)
    reg [NB-1:0] n_last;
    // a search's result starts the sequencer at once (its RES_WIN is there with res_ready)
    wire res_go = (state == S_KWAIT) && (phase == P_SAMPLE) && kres;
    wire seq_go = (state == S_SSTART) || res_go;
    // the sequencer's decision, from the result itself (gng_loop_seq's `updated`): an update that is
    // neither an insertion point nor the epoch's last sample starts the next sample's sweep at once (the
    // early start, LOOP_EARLY_START = 0 cycles after the result strobe), with the sample accepted ahead (nx_*,
    // taken while the sweep runs); the update's marks then arrive while that sweep runs (the moves to the
    // kernel's fix-up unit, the kills to its late list)
    wire upd_now;   // the kernel's res_upd: registered with res_win, so no comparison sits before the start
    wire early_now = upd_now && !(lam_en && lam_hit) && !last_r;
    // Every result that is neither a possible lambda-th update nor the epoch's last, update or not, starts
    // the next sample's sweep at once while H < 2 (elig_a): with the result's release itself (the kernel's
    // auto start, LOOP_AUTO_START = -1 cycles after the strobe: the loop is quiet there) when the sample
    // is there; else with the strobe (early_go) or after S_EARLY, the strobe's cycle and the start's own
    // not counted, so the working cycles after the start are the same. Otherwise an update starts it with
    // the strobe (LOOP_EARLY_START = 0: the kernel takes it in its S_DONE; without the sample the strobe's
    // cycle is not counted, so the start after S_EARLY comes at the same working cycle).
    wire        k_auto;                  // the kernel started the next sweep at the release
    wire [`GNG_GAIN_BITS-1:0] k_gain;    // H, read at the write-back's tail and for elig_a
    wire elig = !(lam_en && lam_hit) && !last_r;
    wire elig_a = elig && !k_gain[`GNG_GAIN_BITS-1];
    wire go_now = elig_a || early_now;   // the next sweep starts at once: the sample booked at its result
    wire auto_ok = (state == S_KWAIT) && (phase == P_SAMPLE) && nx_v && elig_a;
    wire early_go = res_go && go_now && !k_auto && nx_v;
    wire early_wait = res_go && !k_auto && (elig_a || (early_now && !nx_v));
    wire ahead = (state == S_KWAIT) && (phase == P_SAMPLE) && !kres && !nx_v && !last_r;
    wire wait_rdy = ((state == S_IDLE) && !host_start && !host_clear_edges && !nx_v) || (state == S_EARLY);
    assign s_axis_tready = wait_rdy || ahead;
    assign busy = (state != S_IDLE);
    wire take = s_axis_tvalid && s_axis_tready;
    wire held = m_axis_tvalid && !m_axis_tready;
    // the write-back's READs start only in a cycle whose word (if any) is taken, so its steps all fall
    // on working cycles: with a slot's first word the next slot's kernel READ (or, with the last slot's,
    // row 0's adjacency READ, straight through the idle sequencer: rd_start); with row r's capture row
    // r + 1's READ, ADJ_READ_CYCLES working cycles after row r's (the adjacency idle again, row r out; the
    // real cycles since then are at least as many)
    wire rc_ok = (rc >= ROW_READ[2:0]);
    wire wb_load = (state == S_NOUT) && (wsel == 2'd2) && !ldone && !held;
    wire wb_cap = (state == S_EDGES) && (emask == 0) && !rdone && rc_ok && !held;
    wire wb_kgo = wb_load && !slot_last;
    wire wb_sgo = (wb_load && slot_last) || (wb_cap && !r_last);
    // waiting for a sample is not counted (and S_EARLY's take neither: the early start's sample taken
    // ahead costs no cycle, so one taken late must not either); a sample taken ahead costs nothing
    wire wait_in = (wait_rdy && !take) || (state == S_EARLY) || early_wait || (state == S_KSTART && late_a);
    wire counted = !wait_in && !held;
    wire [31:0] sample_cmd = (OP_SWEEP << `GNG_CMD_OP_LSB) | (32'd1 << `GNG_CMD_SEARCH_BIT)
                             | ({31'd0, pend} << `GNG_CMD_DECAY_BIT)
                             | ({{(32 - SB){1'b0}}, s_axis_tdata[`GNG_LOOP_X_LSB +: SB]} << `GNG_CMD_X_LSB)
                             | ({{(32 - SB){1'b0}}, s_axis_tdata[`GNG_LOOP_Y_LSB +: SB]} << `GNG_CMD_Y_LSB);
    // the sample taken ahead, as a command: at a result, decay iff it updates (the kernel's auto start
    // takes it from the released result itself), else pend
    wire [31:0] nx_cmd = (OP_SWEEP << `GNG_CMD_OP_LSB) | (32'd1 << `GNG_CMD_SEARCH_BIT)
                         | ({31'd0, (state == S_KWAIT) ? upd_now : pend} << `GNG_CMD_DECAY_BIT)
                         | ({{(32 - SB){1'b0}}, nx_d[`GNG_LOOP_X_LSB +: SB]} << `GNG_CMD_X_LSB)
                         | ({{(32 - SB){1'b0}}, nx_d[`GNG_LOOP_Y_LSB +: SB]} << `GNG_CMD_Y_LSB);

    // ---------------------------------------------------------------- the kernel and the sequencer
    wire        kdone, kres, kbusy, sdone, s_updated, mark_push, mark_kill;
    wire [31:0] mark_word, res_win;
    wire [CB-1:0] res_x, res_y;
    wire [`GNG_ERR_BITS-1:0] res_err;
    wire        res_valid;
    /* verilator lint_off UNUSEDSIGNAL */  // the loop sequences on done; the other results are the host's later
    wire        sbusy;
    wire [31:0] res_max;
    wire [`GNG_ERR_BITS-1:0] res_maxerr;
    wire [`GNG_DSUM_BITS-1:0] dsum;
    wire [15:0] scycles;
    wire [DEG*AW-1:0] s_age;
    /* verilator lint_on UNUSEDSIGNAL */
    wire [DEG-1:0]    s_valid;
    wire [DEG*IW-1:0] s_nb;
    gng_kernel #(.LANES(LANES), .N_MAX(N_MAX)) u_kernel (
        .clk(clk), .rst(rst), .start((state == S_KSTART && !kbusy) || early_go || wb_kgo),
        .cmd((early_go || auto_ok) ? nx_cmd : cmd_r),
        .arg0(arg0_r), .arg1(arg1_r), .arg2(arg2_r), .arg3(arg3_r),
        .n_active(n_cur), .rate_win(rate_win), .rate_neigh(rate_neigh), .inv_decay(inv_decay),
        .min_dist2(min_dist2), .mark_push(mark_push), .mark_kill(mark_kill), .mark_late(early || early_go),
        .mark_word(mark_word), .hold(k_hold), .tick(counted), .auto_ok(auto_ok),
        .busy(kbusy), .done(kdone), .res_ready(kres), .res_auto(k_auto),
        .res_win(res_win), .res_upd(upd_now), .res_max(res_max), .res_maxerr(res_maxerr), .dsum(dsum),
        .res_x(res_x), .res_y(res_y), .res_err(res_err), .res_valid(res_valid), .gain(k_gain));
    // (the write-back's rows go to the adjacency by rd_start, not as a sequencer command)
    wire [2:0] sop = (phase == P_SAMPLE) ? `GNG_ADJ_OP_UPDATE : (phase == P_IROW) ? `GNG_ADJ_OP_READ :
                     (phase == P_ISPLIT) ? `GNG_ADJ_OP_SPLIT : `GNG_ADJ_OP_CLEAR;
    gng_loop_seq #(.N_MAX(N_MAX), .DEG(DEG)) u_seq (
        .clk(clk), .rst(rst), .start(seq_go), .rd_start(wb_sgo), .op(sop), .result(res_win), .node_a(slot),
        .node_b(mate), .node_c(new_slot),
        .max_age(max_age), .busy(sbusy), .done(sdone), .cycles(scycles), .updated(s_updated),
        .mark_push(mark_push), .mark_kill(mark_kill), .mark_word(mark_word),
        .res_valid(s_valid), .res_nb(s_nb), .res_age(s_age));
    assign trace_valid = res_go;
    assign trace_result = res_win;

    // the lowest pending edge entry of the row taken, one-hot, and its word (AND-OR)
    reg [DEG-1:0] edge_oh;
    reg [IW-1:0]  nb_pick;
    reg [AW-1:0]  age_pick;
    integer j, k;
    always @* begin
        nb_pick = {IW{1'b0}};
        age_pick = {AW{1'b0}};
        for (j = 0; j < DEG; j = j + 1) begin
            edge_oh[j] = emask[j];
            for (k = 0; k < j; k = k + 1) edge_oh[j] = edge_oh[j] & !emask[k];
            if (edge_oh[j]) begin
                nb_pick = nb_pick | c_nb[j*IW +: IW];
                age_pick = age_pick | c_age[j*AW +: AW];
            end
        end
    end

    // The free-slot map. A kill word's (up to three) slots are decoded in two halves into one-hot
    // registers (one LUT a bit), and the next cycle sets the map: bit i = OR over the entries of
    // (enabled, hi[i >> LB], lo[i % 2**LB]), and the slot an insertion takes is cleared the same way, so
    // no bit of the map sees more than two LUT levels (a variable index would be a 1024-bit shifter).
    localparam MEB = `GNG_MARK_ENTRY_BITS;
    localparam PER = `GNG_MARKS_PER_WORD;
    localparam LB = IW / 2;
    localparam HB = IW - LB;
    reg [PER-1:0]        k_en;
    reg [PER*(1<<LB)-1:0] k_lo;
    reg [PER*(1<<HB)-1:0] k_hi;
    reg [(1<<LB)-1:0]    n_lo;
    reg [(1<<HB)-1:0]    n_hi;
    integer p, i;
    always @* begin
        for (i = 0; i < (1 << LB); i = i + 1) n_lo[i] = (new_slot[LB-1:0] == i[LB-1:0]);
        for (i = 0; i < (1 << HB); i = i + 1) n_hi[i] = (new_slot[IW-1:LB] == i[HB-1:0]);
    end
    always @(posedge clk) begin
        for (p = 0; p < PER; p = p + 1) begin
            k_en[p] <= !rst && mark_push && mark_kill && mark_word[`GNG_MARK_COUNT_LSB +: 2] > p[1:0];
            for (i = 0; i < (1 << LB); i = i + 1) k_lo[p*(1<<LB) + i] <= (mark_word[p*MEB +: LB] == i[LB-1:0]);
            for (i = 0; i < (1 << HB); i = i + 1) k_hi[p*(1<<HB) + i] <= (mark_word[p*MEB + LB +: HB] == i[HB-1:0]);
        end
    end
    reg [N_MAX-1:0] fset, fclr;
    always @* begin
        for (i = 0; i < N_MAX; i = i + 1) begin
            fset[i] = 1'b0;
            for (p = 0; p < PER; p = p + 1)
                fset[i] = fset[i] | (k_en[p] & k_hi[p*(1<<HB) + (i >> LB)] & k_lo[p*(1<<LB) + (i % (1 << LB))]);
            fclr[i] = (state == S_IFIN) && from_free && n_hi[i >> LB] && n_lo[i % (1 << LB)];
        end
    end
    // the scanned word: an AND-OR over the words (a variable part-select would be a shifter)
    reg [FW-1:0] fw_sel;
    integer w;
    always @* begin
        fw_sel = {FW{1'b0}};
        for (w = 0; w < NW; w = w + 1)
            if (ptr == w[NWB-1:0]) fw_sel = fw_sel | freem[w*FW +: FW];
    end
    // the lowest set bit of the scanned word, one-hot (each bit an AND with the OR of the bits below: two
    // LUT levels, where fw_r & -fw_r would be a carry chain)
    reg [FW-1:0] fw_low;
    reg          below;
    integer b, q;
    always @* begin
        for (q = 0; q < FW; q = q + 1) begin
            below = 1'b0;
            for (b = 0; b < q; b = b + 1) below = below | fw_r[b];
            fw_low[q] = fw_r[q] & !below;
        end
    end
    // the index of a one-hot free word (an OR per result bit)
    reg [IW-1:0] enc;
    always @* begin
        enc = scan_base;
        for (q = 0; q < FW; q = q + 1)
            if (fw_oh[q]) enc = enc | q[IW-1:0];
    end

    // ---------------------------------------------------------------- the epoch's statistics (the tail)
    // The updates since the epoch's first sample and the kernel's dsum then (held apart from the sample
    // flow: they only watch it). The epoch's distance sum is dsum less that base, in two halves over two
    // register stages (no carry chain longer than the kernel's own halves); dsum is still from the flush
    // sweep on, many cycles before the tail goes out.
    localparam DB = `GNG_DSUM_BITS;
    localparam DH = DB / 2;
    reg          in_epoch;
    reg [31:0]   n_upd;
    reg [DB-1:0] dsum_base;
    reg [DH:0]   dd_lo;           // the low halves' difference, its borrow on top
    reg [DB-DH-1:0] dd_hi, dd_hi2;  // the high halves' difference, then less the borrow
    wire [DB-1:0] dd = {dd_hi2, dd_lo[DH-1:0]};
    always @(posedge clk) begin
        dd_lo <= {1'b0, dsum[DH-1:0]} - {1'b0, dsum_base[DH-1:0]};
        dd_hi <= dsum[DB-1:DH] - dsum_base[DB-1:DH];
        dd_hi2 <= dd_hi - {{(DB-DH-1){1'b0}}, dd_lo[DH]};
        if (rst) begin
            in_epoch <= 1'b0;
            n_upd <= 32'd0;
            dsum_base <= {DB{1'b0}};
        end else if (take && !in_epoch) begin
            in_epoch <= 1'b1;
            n_upd <= 32'd0;
            dsum_base <= dsum;
        end else if ((state == S_SWAIT && !booked && phase == P_SAMPLE && s_updated) || (res_go && go_now && upd_now)) begin
            n_upd <= n_upd + 32'd1;
        end else if (state == S_ENDOUT && m_axis_tready && m_axis_tlast) begin
            in_epoch <= 1'b0;
        end
    end

    localparam [31:0] OP_SWEEP = `GNG_OP_SWEEP, OP_READ = `GNG_OP_READ, OP_WRITE = `GNG_OP_WRITE;
    localparam [31:0] VALID_ARG = 32'd1 << `GNG_ARG0_VALID_BIT;
    localparam [1:0] TAG_EDGE = `GNG_LOOP_TAG_EDGE, TAG_END = `GNG_LOOP_TAG_END;
    always @(posedge clk) begin
        if (rst) begin
            state <= S_IDLE;
            phase <= P_SAMPLE;
            irq <= 1'b0;
            cycles <= 32'd0;
            cmd_r <= 32'd0;
            arg0_r <= 32'd0;
            arg1_r <= 32'd0;
            arg2_r <= 32'd0;
            arg3_r <= 32'd0;
            last_r <= 1'b0;
            pend <= 1'b0;
            booked <= 1'b0;
            ins_due <= 1'b0;
            early <= 1'b0;
            k_hold <= 1'b0;
            late_a <= 1'b0;
            nx_v <= 1'b0;
            s_seen <= 1'b0;
            vc <= 16'd0;
            slot <= 0;
            wsel <= 2'd0;
            edges <= 0;
            emask <= 0;
            cap_y <= 0;
            cap_e <= 0;
            c_nb <= 0;
            c_age <= 0;
            rrow <= 0;
            erow <= 0;
            slot_last <= 1'b0;
            ldone <= 1'b0;
            r_last <= 1'b0;
            rdone <= 1'b0;
            rc <= 3'd0;
            n_cur <= 0;
            n_last <= 0;
            n_nodes <= 0;
            lam_cnt <= 0;
            lam_m1 <= 0;
            lam_hit <= 1'b0;
            lam_en <= 1'b0;
            freem <= {N_MAX{1'b0}};
            free_cnt <= 0;
            live_r <= 0;
            mate <= 0;
            new_slot <= 0;
            cur_nb <= 0;
            scan_base <= 0;
            best_v <= 1'b0;
            from_free <= 1'b0;
            ptr <= 0;
            ptr_last <= 0;
            m_axis_tdata <= 32'd0;
            m_axis_tvalid <= 1'b0;
            m_axis_tlast <= 1'b0;
        end else begin
            if (irq_ack) irq <= 1'b0;
            // idle for a sample counts while the kernel finishes a search (not its done cycle): a sample
            // taken then waits for it in S_KSTART, so the count is the same whatever the stream pauses
            if (counted) cycles <= cycles + 32'd1;
            // the update's end in working cycles: its sequencer done (seen) and as many working cycles
            // since its start as it took (the same cycle without stream pauses)
            if (counted) vc <= vc + 16'd1;
            if (counted && rc != 3'd7) rc <= rc + 3'd1;
            if (sdone) s_seen <= 1'b1;
            if (ahead && take) begin
                nx_v <= 1'b1;
                nx_d <= s_axis_tdata[`GNG_LOOP_Y_LSB+SB-1:0];
                nx_last <= s_axis_tlast;
            end
            if (k_hold && (sdone || s_seen) && vc >= scycles) k_hold <= 1'b0;
            lam_m1 <= lam - 1'b1;
            lam_en <= |lam;
            lam_hit <= (lam_cnt >= lam_m1);  // >=: a smaller lam written mid-run is due at once
            n_last <= n_cur - 1'b1;
            ptr_last <= n_last[FWB +: NWB];
            n_nodes <= n_cur;
            freem <= (freem | fset) & ~fclr;  // kills set, the slot an insertion takes cleared
            if (mark_push && mark_kill) free_cnt <= free_cnt + {{(NB - 2){1'b0}}, mark_word[`GNG_MARK_COUNT_LSB +: 2]};
            else if (state == S_IFIN && from_free) free_cnt <= free_cnt - 1'b1;
            case (state)
                S_IDLE: if (host_start) begin
                    n_cur <= n_active;   // a graph load: its node count, nothing free, a new phase
                    lam_cnt <= 0;
                    freem <= {N_MAX{1'b0}};
                    free_cnt <= 0;
                    cmd_r <= host_cmd;
                    arg0_r <= host_arg0;
                    arg1_r <= host_arg1;
                    arg2_r <= host_arg2;
                    arg3_r <= host_arg3;
                    phase <= P_HOST;
                    state <= S_KSTART;
                end else if (host_clear_edges) begin
                    phase <= P_CLEAR;
                    state <= S_SSTART;
                end else if (nx_v) begin  // the sample taken ahead
                    cmd_r <= nx_cmd;
                    last_r <= nx_last;
                    nx_v <= 1'b0;
                    phase <= P_SAMPLE;
                    state <= S_KSTART;
                end else if (take) begin
                    cmd_r <= sample_cmd;
                    last_r <= s_axis_tlast;
                    phase <= P_SAMPLE;
                    state <= S_KSTART;
                end
                S_EARLY: if (take) begin  // an early start waiting for its sample (not counted)
                    cmd_r <= sample_cmd;
                    last_r <= s_axis_tlast;
                    state <= S_KSTART;
                end
                S_KSTART: if (!kbusy) begin  // the kernel takes the command (once a search's root is in)
                    late_a <= 1'b0;
                    state <= S_KWAIT;
                    if (phase == P_NODE) begin  // the write-back's slot 0: its result a slot's words later
                        wsel <= 2'd0;
                        ldone <= 1'b0;
                        state <= S_NOUT;
                    end
                end
                S_KWAIT: if (phase == P_SAMPLE ? kres : kdone) begin  // a search: the sequencer starts on its result
                    case (phase)
                        P_SAMPLE: begin
                            booked <= 1'b0;
                            early <= 1'b0;
                            s_seen <= 1'b0;
                            vc <= early_wait ? 16'd0 : 16'd1;  // working cycles since the sequencer's start
                            state <= S_SWAIT;
                            if (go_now) begin  // the early start: booked here, the next sweep at once
                                booked <= 1'b1;
                                pend <= upd_now;
                                if (lam_en && upd_now) lam_cnt <= lam_cnt + 1'b1;
                                ins_due <= 1'b0;
                                early <= 1'b1;
                                k_hold <= 1'b1;
                                if (k_auto || nx_v) begin  // the kernel took it at the release or with the strobe
                                    cmd_r <= nx_cmd;
                                    last_r <= nx_last;
                                    nx_v <= 1'b0;
                                    state <= S_KWAIT;
                                end else begin
                                    late_a <= elig_a;
                                    state <= S_EARLY;
                                end
                            end
                        end
                        P_FLUSH: begin  // the write-back: READ slot 0
                            pend <= 1'b0;
                            slot <= 0;
                            cmd_r <= OP_READ << `GNG_CMD_OP_LSB;
                            arg0_r <= 32'd0;
                            phase <= P_NODE;
                            state <= S_KSTART;
                        end
                        P_IFLUSH: if (res_max[`GNG_RES_FOUND_BIT]) begin  // top: its row
                            slot <= res_max[IW-1:0];
                            phase <= P_IROW;
                            state <= S_SSTART;
                        end else begin
                            state <= S_IEND;
                        end
                        P_INB: begin  // a neighbour's error against the best so far
                            c_gt <= res_err > best_err;
                            c_eq <= res_err == best_err;
                            c_lt <= cur_nb < mate;
                            state <= S_INB2;
                        end
                        P_ITOP: begin
                            top_err <= res_err;
                            top_x <= res_x;
                            top_y <= res_y;
                            ptr <= 0;
                            scan_base <= 0;
                            state <= S_ISCAN;
                        end
                        P_IWT: begin  // the mate's new error
                            arg0_r <= {{(32 - IW){1'b0}}, mate} | VALID_ARG;
                            arg1_r <= {{(32 - CB){1'b0}}, best_x};
                            arg2_r <= {{(32 - CB){1'b0}}, best_y};
                            arg3_r <= p_m[`GNG_RATE_FRAC_BITS +: EW];
                            phase <= P_IWM;
                            state <= S_KSTART;
                        end
                        P_IWM: begin  // the new node at the midpoint, error 0
                            arg0_r <= {{(32 - IW){1'b0}}, new_slot} | VALID_ARG;
                            arg1_r <= {{(32 - CB){1'b0}}, sx[CB:1]};
                            arg2_r <= {{(32 - CB){1'b0}}, sy[CB:1]};
                            arg3_r <= 32'd0;
                            phase <= P_IWN;
                            state <= S_KSTART;
                        end
                        P_IWN: begin
                            phase <= P_ISPLIT;
                            state <= S_SSTART;
                        end
                        default: state <= S_IDLE;  // P_HOST
                    endcase
                end
                S_SSTART: state <= S_SWAIT;  // the sequencer takes the command
                S_SWAIT: if (phase == P_SAMPLE && !booked) begin  // the update known: its bookkeeping
                    booked <= 1'b1;
                    pend <= s_updated;
                    if (s_updated && lam_en) lam_cnt <= lam_hit ? 0 : lam_cnt + 1'b1;
                    ins_due <= s_updated && lam_en && lam_hit;  // the lam-th update: an insertion is due
                end else if (sdone) begin
                    case (phase)
                        P_SAMPLE: begin
                            if (ins_due) begin
                                state <= S_ICHK;
                            end else if (last_r) begin  // the flush sweep: the last marks and decay, no search
                                cmd_r <= (OP_SWEEP << `GNG_CMD_OP_LSB) | ({31'd0, pend} << `GNG_CMD_DECAY_BIT);
                                phase <= P_FLUSH;
                                state <= S_KSTART;
                            end else begin
                                state <= S_IDLE;
                            end
                        end
                        P_IROW: begin
                            emask <= s_valid;
                            c_nb <= s_nb;
                            best_v <= 1'b0;
                            state <= S_INB;
                        end
                        P_ISPLIT: state <= S_IFIN;
                        default: state <= S_IDLE;  // P_CLEAR
                    endcase
                end
                S_ICHK: begin
                    live_r <= n_cur - free_cnt;
                    state <= S_ICHK2;
                end
                S_ICHK2: if (live_r < max_nodes) begin  // the sweep that finds top
                    cmd_r <= OP_SWEEP << `GNG_CMD_OP_LSB;
                    phase <= P_IFLUSH;
                    state <= S_KSTART;
                end else begin
                    state <= S_IEND;
                end
                S_INB: if (emask == 0) begin
                    if (best_v) begin  // read top
                        cmd_r <= OP_READ << `GNG_CMD_OP_LSB;
                        arg0_r <= {{(32 - IW){1'b0}}, slot};
                        phase <= P_ITOP;
                        state <= S_KSTART;
                    end else begin
                        state <= S_IEND;  // top has no neighbour: no insertion
                    end
                end else begin  // read the next neighbour
                    cmd_r <= OP_READ << `GNG_CMD_OP_LSB;
                    arg0_r <= {{(32 - IW){1'b0}}, nb_pick};
                    cur_nb <= nb_pick;
                    emask <= emask & ~edge_oh;
                    phase <= P_INB;
                    state <= S_KSTART;
                end
                S_INB2: begin
                    if (!best_v || c_gt || (c_eq && c_lt)) begin
                        best_v <= 1'b1;
                        mate <= cur_nb;
                        best_err <= res_err;
                        best_x <= res_x;
                        best_y <= res_y;
                    end
                    state <= S_INB;
                end
                S_ISCAN: begin
                    fw_r <= fw_sel;
                    state <= S_ISCAN2;
                end
                S_ISCAN2: begin
                    fw_oh <= fw_low;  // the lowest free bit, one-hot
                    if (fw_r != 0) begin
                        state <= S_IENC;
                    end else if (ptr == ptr_last) begin  // nothing free: the next slot
                        new_slot <= n_cur[IW-1:0];
                        from_free <= 1'b0;
                        state <= S_IMUL1;
                    end else begin
                        ptr <= ptr + 1'b1;
                        scan_base <= scan_base + FW[IW-1:0];
                        state <= S_ISCAN;
                    end
                end
                S_IENC: begin
                    new_slot <= enc;
                    from_free <= 1'b1;
                    state <= S_IMUL1;
                end
                S_IMUL1: begin
                    p_t <= top_err * split;
                    p_m <= best_err * split;
                    sx <= {1'b0, top_x} + {1'b0, best_x};
                    sy <= {1'b0, top_y} + {1'b0, best_y};
                    state <= S_IMUL2;
                end
                S_IMUL2: begin  // top's new error
                    cmd_r <= OP_WRITE << `GNG_CMD_OP_LSB;
                    arg0_r <= {{(32 - IW){1'b0}}, slot} | VALID_ARG;
                    arg1_r <= {{(32 - CB){1'b0}}, top_x};
                    arg2_r <= {{(32 - CB){1'b0}}, top_y};
                    arg3_r <= p_t[`GNG_RATE_FRAC_BITS +: EW];
                    phase <= P_IWT;
                    state <= S_KSTART;
                end
                S_IFIN: begin
                    if (!from_free) n_cur <= n_cur + 1'b1;
                    state <= S_IEND;
                end
                S_IEND: if (last_r) begin  // the epoch's flush sweep, the pending decay with it
                    cmd_r <= (OP_SWEEP << `GNG_CMD_OP_LSB) | ({31'd0, pend} << `GNG_CMD_DECAY_BIT);
                    phase <= P_FLUSH;
                    state <= S_KSTART;
                end else begin
                    state <= S_IDLE;
                end
                // The slots, one word a cycle (LOOP_NODE_WORDS a slot): S_KSTART started slot 0's READ and
                // a slot's time passes with no word (m_axis_tvalid low); then with each slot's first word
                // (wsel 2, the last slot's error taken) its y and error are captured and the next slot's
                // kernel READ starts (the kernel takes it in its S_DONE; arg0 moves on a cycle later, after
                // the kernel's S_NODE1 used it), its result there NODE_OP_CYCLES - 1 cycles later, with
                // the next first word; with the last slot's, row 0's adjacency READ starts (rd_start). A word held
                // (TREADY low) stops the loop: the READ in flight is done by its use, and its result stays
                // in the kernel until the next READ, which starts only when the result is captured.
                S_NOUT: if (!held) begin
                    case (wsel)
                        2'd0: begin
                            m_axis_tdata <= {{(32 - CB){1'b0}}, cap_y};
                            arg0_r <= arg0_r + 32'd1;
                            slot_last <= ({{(NB - IW){1'b0}}, arg0_r[IW-1:0]} == n_last);
                        end
                        2'd1: m_axis_tdata <= cap_e;
                        default: if (!ldone) begin
                            m_axis_tdata <= ({{31{1'b0}}, res_valid} << `GNG_LOOP_NODE_VALID_BIT) | {{(32 - CB){1'b0}}, res_x};
                            m_axis_tvalid <= 1'b1;
                            m_axis_tlast <= 1'b0;
                            cap_y <= res_y;
                            cap_e <= res_err;
                            if (slot_last) begin  // row 0's READ (wb_sgo; `slot` is 0 here)
                                ldone <= 1'b1;
                                rrow <= slot;
                                r_last <= ({{(NB - IW){1'b0}}, slot} == n_last);
                                slot <= slot + 1'b1;
                                rc <= 3'd1;
                            end
                        end else begin  // the last slot out: the rows
                            m_axis_tvalid <= 1'b0;
                            emask <= 0;
                            rdone <= 1'b0;
                            phase <= P_ROW;
                            state <= S_EDGES;
                        end
                    endcase
                    wsel <= (wsel == 2'd2) ? 2'd0 : wsel + 2'd1;
                end
                // The rows: the EDGE words one a cycle (LOOP_EDGE_CYCLES), each loaded as the last is taken;
                // with a row's last word taken (or none), the row read is captured (its entries above it
                // pending) and the next row's READ starts, once ADJ_READ_CYCLES working cycles have passed
                // since the row's own READ started; after the last row's words the tail's first word.
                // A word held stops the loop as above: the READ in flight is done by its capture.
                S_EDGES: if (!held) begin
                    if (emask != 0) begin
                        m_axis_tdata <= ({30'd0, TAG_EDGE} << `GNG_LOOP_TAG_LSB)
                                        | ({{(32 - AW){1'b0}}, age_pick} << `GNG_LOOP_EDGE_AGE_LSB)
                                        | ({{(32 - IW){1'b0}}, erow} << `GNG_LOOP_EDGE_A_LSB) | {{(32 - IW){1'b0}}, nb_pick};
                        m_axis_tvalid <= 1'b1;
                        m_axis_tlast <= 1'b0;
                        emask <= emask & ~edge_oh;
                        edges <= edges + 1'b1;
                    end else if (!rdone) begin
                        m_axis_tvalid <= 1'b0;
                        if (rc_ok) begin  // row rrow taken; the next row's READ (wb_sgo) unless it was the last
                            for (j = 0; j < DEG; j = j + 1)
                                emask[j] <= s_valid[j] && s_nb[j*IW +: IW] > rrow;
                            c_nb <= s_nb;
                            c_age <= s_age;
                            erow <= rrow;
                            if (r_last) begin
                                rdone <= 1'b1;
                            end else begin
                                rrow <= slot;
                                r_last <= ({{(NB - IW){1'b0}}, slot} == n_last);
                                slot <= slot + 1'b1;
                                rc <= 3'd1;
                            end
                        end
                    end else begin  // the tail's first word: the updates
                        m_axis_tdata <= n_upd;
                        m_axis_tvalid <= 1'b1;
                        m_axis_tlast <= 1'b0;
                        wsel <= 2'd0;
                        state <= S_ENDOUT;
                    end
                end
                S_ENDOUT: if (m_axis_tready) begin  // each next word loaded as the last is taken; END last
                    if (m_axis_tlast) begin
                        m_axis_tvalid <= 1'b0;
                        m_axis_tlast <= 1'b0;
                        edges <= 0;
                        irq <= 1'b1;
                        phase <= P_SAMPLE;
                        state <= S_IDLE;
                    end else begin
                        case (wsel)
                            2'd0: m_axis_tdata <= dd[31:0];
                            2'd1: m_axis_tdata <= {{(64 - DB){1'b0}}, dd[DB-1:32]};
                            2'd2: m_axis_tdata <= k_gain;
                            default: m_axis_tdata <= ({30'd0, TAG_END} << `GNG_LOOP_TAG_LSB) | {{(32 - EB){1'b0}}, edges};
                        endcase
                        m_axis_tlast <= (wsel == 2'd3);
                        wsel <= wsel + 2'd1;
                    end
                end
                default: state <= S_IDLE;
            endcase
        end
    end
endmodule
